// RobEthiApp: the one script. It keeps the negotiation history live by polling the
// server-rendered fragment every two seconds; without JavaScript the page still works
// (reload it). The fragment is replaced only when it changed, so screen readers hear
// a new negotiation once, through the region's aria-live.
(function () {
  "use strict";
  var region = document.querySelector("[data-live]");
  if (!region) { return; }
  var url = region.getAttribute("data-live");
  var last = null;
  function poll() {
    fetch(url, { credentials: "same-origin", headers: { "Accept": "text/html" } })
      .then(function (response) { return response.ok ? response.text() : null; })
      .then(function (html) {
        if (html === null) { return; }
        if (html !== last) {
          if (last !== null || html.trim() !== region.innerHTML.trim()) { region.innerHTML = html; }
          last = html;
        }
      })
      .catch(function () { /* the robot is busy or away: try again at the next tick */ })
      .then(function () { window.setTimeout(poll, 2000); });
  }
  poll();
}());
