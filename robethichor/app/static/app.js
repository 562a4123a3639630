// RobEthiApp: the one script. Without JavaScript every page still works (the card
// screen shows one menu per card, the history is reloaded by hand); with it:
//  * the negotiation history stays live: a server-rendered fragment pushed by server-sent
//    events (polled every 2 s when the browser or the robot cannot stream), replaced only
//    when it changed, so screen readers hear a new negotiation once through aria-live;
//  * the cards of the profile screen move between levels by drag (pointer events, so
//    touch works) or by the arrow keys; each card's menu stays the form's real control;
//  * the disclosure order of the status screen is reordered the same two ways (its
//    up/down buttons, which submit, are what works without JavaScript).
(function () {
  "use strict";

  function history() {
    var region = document.querySelector("[data-live]");
    if (!region) { return; }
    var url = region.getAttribute("data-live");
    var events = region.getAttribute("data-events");
    var last = null;
    function show(html) {
      // Replaced only when it changed, so a screen reader hears a new negotiation once.
      if (html && html !== last) {
        if (last !== null || html.trim() !== region.innerHTML.trim()) { region.innerHTML = html; }
        last = html;
      }
    }
    function poll() {
      region.setAttribute("data-live-mode", "poll");
      fetch(url, { credentials: "same-origin", headers: { "Accept": "text/html" } })
        .then(function (response) { return response.ok ? response.text() : null; })
        .then(show)
        .catch(function () { /* the robot is busy or away: try again at the next tick */ })
        .then(function () { window.setTimeout(poll, 2000); });
    }
    if (!events || typeof window.EventSource !== "function") { poll(); return; }
    var source = new window.EventSource(events);
    source.addEventListener("open", function () { region.setAttribute("data-live-mode", "sse"); });
    source.addEventListener("history", function (event) {
      region.setAttribute("data-version", event.lastEventId);
      show(event.data);
    });
    source.addEventListener("error", function () {
      // A dropped stream reconnects by itself; one that is refused (503, not paired) polls.
      if (source.readyState === window.EventSource.CLOSED) { poll(); }
    });
  }

  function sorter(form) {
    var levels = Array.prototype.slice.call(form.querySelectorAll(".level"));
    var live = form.querySelector("#sort-live");
    form.classList.add("enhanced");

    function place(card, level) {
      level.querySelector(".deck").appendChild(card);
      card.querySelector("select").value = level.getAttribute("data-level");
      var name = level.getAttribute("data-name");
      card.querySelector(".where").textContent = ", " + name;
      live.textContent = card.querySelector(".what").textContent + ": " + name;
    }

    function levelAt(x, y) {
      var hit = document.elementFromPoint(x, y);
      return hit ? hit.closest(".level") : null;
    }

    Array.prototype.forEach.call(form.querySelectorAll(".card"), function (card) {
      var handle = card.querySelector(".handle");
      handle.hidden = false;
      handle.addEventListener("keydown", function (event) {
        var at = levels.indexOf(card.closest(".level"));
        var to = at;
        if (event.key === "ArrowUp" || event.key === "ArrowLeft") { to = Math.max(0, at - 1); }
        else if (event.key === "ArrowDown" || event.key === "ArrowRight") { to = Math.min(levels.length - 1, at + 1); }
        else if (event.key === "Home") { to = 0; }
        else if (event.key === "End") { to = levels.length - 1; }
        else { return; }
        event.preventDefault();
        if (to !== at) { place(card, levels[to]); handle.focus(); }
      });
      var over = null;
      function mark(level) {
        if (over) { over.classList.remove("over"); }
        over = level;
        if (over) { over.classList.add("over"); }
      }
      handle.addEventListener("pointerdown", function (event) {
        if (event.button !== 0) { return; }
        handle.setPointerCapture(event.pointerId);
        card.classList.add("dragging");
      });
      handle.addEventListener("pointermove", function (event) {
        if (card.classList.contains("dragging")) { mark(levelAt(event.clientX, event.clientY)); }
      });
      function end(event, drop) {
        if (!card.classList.contains("dragging")) { return; }
        card.classList.remove("dragging");
        mark(null);
        var level = drop ? levelAt(event.clientX, event.clientY) : null;
        if (level && level !== card.closest(".level")) { place(card, level); handle.focus(); }
      }
      handle.addEventListener("pointerup", function (event) { end(event, true); });
      handle.addEventListener("pointercancel", function (event) { end(event, false); });
    });
  }

  // The disclosure order: each condition's hidden o-<index> field holds its position;
  // moving an item by drag or by the arrow keys renumbers them, and "Save" sends them.
  function order(list) {
    var live = document.getElementById("order-live");
    var at = list.getAttribute("data-at");
    list.classList.add("enhanced");

    function items() { return Array.prototype.slice.call(list.children); }
    function renumber(moved) {
      var all = items();
      all.forEach(function (li, k) {
        var where = at.replace("{pos}", k + 1).replace("{total}", all.length);
        li.querySelector(".pos").textContent = (k + 1) + ".";
        li.querySelector("input[type=hidden]").value = String(k + 1);
        li.querySelector(".where").textContent = ", " + where;
        // The buttons (the single-pointer way, which submits) follow the new order too.
        var up = li.querySelector("button[value^='up:']");
        var down = li.querySelector("button[value^='down:']");
        if (up) { up.disabled = k === 0; }
        if (down) { down.disabled = k === all.length - 1; }
        if (li === moved) { live.textContent = li.querySelector(".what").textContent + ", " + where; }
      });
    }
    function moveTo(li, to) {
      var all = items();
      var from = all.indexOf(li);
      to = Math.max(0, Math.min(all.length - 1, to));
      if (to === from) { return; }
      if (to > from) { list.insertBefore(li, all[to].nextSibling); }
      else { list.insertBefore(li, all[to]); }
      renumber(li);
      li.querySelector(".handle").focus();
    }
    items().forEach(function (li) {
      var handle = li.querySelector(".handle");
      handle.hidden = false;
      handle.addEventListener("keydown", function (event) {
        var here = items().indexOf(li);
        var to;
        if (event.key === "ArrowUp" || event.key === "ArrowLeft") { to = here - 1; }
        else if (event.key === "ArrowDown" || event.key === "ArrowRight") { to = here + 1; }
        else if (event.key === "Home") { to = 0; }
        else if (event.key === "End") { to = items().length - 1; }
        else { return; }
        event.preventDefault();
        moveTo(li, to);
      });
      var over = null;
      function mark(target) {
        if (over) { over.classList.remove("over"); }
        over = target;
        if (over) { over.classList.add("over"); }
      }
      function target(event) {
        var hit = document.elementFromPoint(event.clientX, event.clientY);
        var found = hit ? hit.closest("li") : null;
        return found && found.parentNode === list ? found : null;
      }
      handle.addEventListener("pointerdown", function (event) {
        if (event.button !== 0) { return; }
        handle.setPointerCapture(event.pointerId);
        li.classList.add("dragging");
      });
      handle.addEventListener("pointermove", function (event) {
        if (li.classList.contains("dragging")) { mark(target(event)); }
      });
      function end(event, drop) {
        if (!li.classList.contains("dragging")) { return; }
        li.classList.remove("dragging");
        mark(null);
        var onto = drop ? target(event) : null;
        if (onto && onto !== li) { moveTo(li, items().indexOf(onto)); }
      }
      handle.addEventListener("pointerup", function (event) { end(event, true); });
      handle.addEventListener("pointercancel", function (event) { end(event, false); });
    });
  }

  history();
  Array.prototype.forEach.call(document.querySelectorAll("[data-sorter]"), sorter);
  Array.prototype.forEach.call(document.querySelectorAll("[data-order]"), order);
}());
