"""The ROS bridge's bounds without a network: newest message per topic, capped reports.

Measured on main 1e89d72: one 10,000-key ``user_status`` held the bridge's only
worker for 42 s, and its report (1.87 MB) exceeded the bridge's own 1 MiB
``MAX_PAYLOAD``. The live behaviour, over a real router, is in test_ros_bridge.py.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

from robethichor.ros import _bridge
from robethichor.ros._reasoner import Report
from robethichor.ros._types import MAX_PAYLOAD

BAD = Path(__file__).parent.parent / "data" / "bad"


def test_a_topic_keeps_only_its_newest_payload_and_the_longest_waiting_topic_goes_first():
    latest = _bridge._Latest()
    assert latest.put("user_status", b"1") is False
    assert latest.put("monitored_properties", b"a") is False
    assert latest.put("user_status", b"2") is True  # replaced, and now behind the context
    assert latest.put("user_status", b"3") is True
    assert latest.take() == ("monitored_properties", b"a")
    assert latest.take() == ("user_status", b"3")
    taken: list[object] = []
    worker = threading.Thread(target=lambda: taken.append(latest.take()))
    worker.start()
    latest.close()
    worker.join(10)
    assert not worker.is_alive() and taken == [None]


def test_a_report_of_the_issues_size_is_cut_to_the_bridges_limit():
    warnings = "; ".join(f"legacy:condition_{i}, named by a condition assertion, is not a "
                         "status condition of the loaded ontologies: it weighs 0"
                         for i in range(10_000))
    report = Report("user_status", "warning", warnings, accepted=True)
    assert len(report.to_json()) > MAX_PAYLOAD  # over the limit, as the issue's 1.87 MB was
    text = report.to_json(limit=_bridge.REPORT_LIMIT)
    assert _bridge.REPORT_LIMIT < len(text) + 64 <= MAX_PAYLOAD
    body = json.loads(text)
    assert body["message"].startswith("legacy:condition_0,")
    assert body["message"].endswith(f"[cut: the report is capped at {_bridge.REPORT_LIMIT} bytes]")
    short = Report("user_status", "unreadable", "no")
    assert short.to_json(limit=_bridge.REPORT_LIMIT) == short.to_json()


def test_the_issues_10000_key_status_is_refused_by_the_reasoner_naming_the_cap():
    from robethichor.ros import RosReasoner, load_bridge_domain

    reasoner = RosReasoner(load_bridge_domain(), name="/robot_a")
    outcome = reasoner.on_user_status((BAD / "status_10000_conditions.json").read_text())
    assert outcome.report is not None and outcome.report.accepted is False
    assert "10000 conditions in one status, more than the cap of 500" in outcome.report.message
    assert len(outcome.report.to_json()) < 1000
    assert reasoner.user_status_reply() == "{}"  # nothing changed
