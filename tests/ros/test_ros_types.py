"""rmw_zenoh conventions without a network: type hashes, CDR, key expressions, tokens, attachments.

The expected hashes and key expressions are published values (rmw_zenoh's
design document, and the ROS 2 type descriptions of std_msgs and
builtin_interfaces); the service hashes, for which no published value exists,
are checked against zenoh-ros2-sdk, an independent implementation of REP-2011
given the same definitions.
"""

from __future__ import annotations

import pytest
from zenoh_ros2_sdk.attachment import Attachment as SdkAttachment
from zenoh_ros2_sdk.qos import QosProfile
from zenoh_ros2_sdk.utils import compute_service_type_hash, get_type_hash

from robethichor._errors import InputError
from robethichor.ros import HUMBLE_TYPE_HASH, MalformedMessage, RosDistro, TypeSupport
from robethichor.ros._graph import (
    DEFAULT_QOS,
    Attachment,
    EntityKind,
    data_key,
    endpoint_token,
    node_token,
    qualified_name,
    valid_namespace,
)
from robethichor.ros._types import NEGOTIATION_SERVICE, STRING, USER_STATUS_SERVICE, dds_type_name

#: std_msgs/msg/String, as rmw_zenoh's design document prints it in its key expressions.
STRING_RIHS01 = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
#: builtin_interfaces/msg/Time, from its generated ROS 2 type description.
TIME_RIHS01 = "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197"


@pytest.fixture(scope="module")
def jazzy() -> TypeSupport:
    return TypeSupport(RosDistro.JAZZY)


def test_string_hash_is_the_published_one(jazzy):
    assert jazzy.rihs01(STRING) == STRING_RIHS01
    assert jazzy.type_hash(STRING) == STRING_RIHS01


def test_nested_message_hash_is_the_published_one(jazzy):
    assert jazzy.rihs01("builtin_interfaces/msg/Time") == TIME_RIHS01


@pytest.mark.parametrize(
    ("service", "request_text", "response_text"),
    [
        # The SDK wants the placeholder member rosidl gives an empty request.
        (USER_STATUS_SERVICE, "uint8 structure_needs_at_least_one_member", "string data"),
        (NEGOTIATION_SERVICE, "string[] tasks", "string outcome\nint32 rounds"),
    ],
)
def test_service_hashes_agree_with_an_independent_implementation(
    jazzy, service, request_text, response_text
):
    ours = jazzy.rihs01(service)
    assert ours.startswith("RIHS01_") and len(ours) == 7 + 64
    assert ours == compute_service_type_hash(service, request_text, response_text)


def test_the_two_services_and_string_hash_differently(jazzy):
    hashes = {jazzy.rihs01(t) for t in (STRING, USER_STATUS_SERVICE, NEGOTIATION_SERVICE)}
    assert len(hashes) == 3
    assert jazzy.rihs01(STRING) == get_type_hash(STRING, "string data")


def test_humble_writes_the_placeholder():
    humble = TypeSupport(RosDistro.HUMBLE)
    assert humble.type_hash(STRING) == HUMBLE_TYPE_HASH == "TypeHashNotSupported"
    assert humble.type_hash(USER_STATUS_SERVICE) == HUMBLE_TYPE_HASH
    assert humble.rihs01(STRING) == STRING_RIHS01  # the hash itself does not depend on it


def test_cdr_round_trip_and_layout(jazzy):
    payload = jazzy.encode_string('{"d1": 2}')
    # Little-endian CDR header, then the length including the NUL, the bytes, the NUL.
    assert payload[:4] == b"\x00\x01\x00\x00"
    assert int.from_bytes(payload[4:8], "little") == len('{"d1": 2}') + 1
    assert jazzy.decode_string(payload) == '{"d1": 2}'
    assert jazzy.decode_string(jazzy.encode_string("é")) == "é"


def test_service_messages_encode(jazzy):
    response = jazzy.encode(f"{USER_STATUS_SERVICE}_Response", data="{}")
    assert jazzy.decode(f"{USER_STATUS_SERVICE}_Response", response).data == "{}"
    request = jazzy.encode(f"{NEGOTIATION_SERVICE}_Request", tasks=["t1"])
    assert list(jazzy.decode(f"{NEGOTIATION_SERVICE}_Request", request).tasks) == ["t1"]


@pytest.mark.parametrize("payload", [b"", b"\x00\x01\x00\x00\xff\xff\xff\x7f", b"\x07" * 3,
                                     b"\x00\x01\x00\x00\x05\x00\x00\x00\xff\xfe\xfd\xfc\x00"])
def test_malformed_payloads_are_refused(jazzy, payload):
    with pytest.raises(MalformedMessage):
        jazzy.decode_string(payload)


def test_dds_type_names():
    assert dds_type_name(STRING) == "std_msgs::msg::dds_::String_"
    assert dds_type_name(USER_STATUS_SERVICE) == (
        "robethichor_interfaces::srv::dds_::UserStatusService_")


def test_key_expressions_follow_the_design_document():
    string = dds_type_name(STRING)
    assert data_key(0, "/chatter", string, STRING_RIHS01) == f"0/chatter/{string}/{STRING_RIHS01}"
    assert data_key(0, qualified_name("/robot1", "chatter"), string, STRING_RIHS01) == (
        f"0/robot1/chatter/{string}/{STRING_RIHS01}")
    assert qualified_name("/robot_a", "/negotiation_msgs") == "/negotiation_msgs"


def test_liveliness_tokens_follow_the_design_document():
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    assert node_token(2, zid, 0, "/", "listener") == f"@ros2_lv/2/{zid}/0/0/NN/%/%/listener"
    token = endpoint_token(2, zid, 0, 10, EntityKind.SUBSCRIPTION, "/", "listener", "/chatter",
                           dds_type_name(STRING), STRING_RIHS01)
    assert token == (f"@ros2_lv/2/{zid}/0/10/MS/%/%/listener/%chatter/"
                     f"std_msgs::msg::dds_::String_/{STRING_RIHS01}/::,10:,:,:,,")
    namespaced = endpoint_token(0, zid, 0, 1, EntityKind.PUBLISHER, "/robot_a", "n",
                                "/robot_a/active_profile", "T", HUMBLE_TYPE_HASH)
    assert "/%robot_a/n/%robot_a%active_profile/T/TypeHashNotSupported/" in namespaced


def test_qos_token_reads_back_as_ros_defaults_with_depth_10():
    decoded = QosProfile.decode(DEFAULT_QOS.encode())
    assert decoded.history_depth == 10
    assert decoded == QosProfile(history_depth=10)


def test_attachment_matches_the_sdk_both_ways():
    ours = Attachment(7, 1_700_000_000_123_456_789, bytes(range(16)))
    theirs = SdkAttachment.from_bytes(ours.encode())
    assert (theirs.sequence_id, theirs.timestamp_ns, theirs.gid) == (
        ours.sequence, ours.timestamp_ns, ours.gid)
    back = Attachment.decode(SdkAttachment(3, 4, b"\x01" * 16).to_bytes())
    assert back == Attachment(3, 4, b"\x01" * 16)
    with pytest.raises(ValueError):
        Attachment.decode(b"\x01\x02")


@pytest.mark.parametrize("bad", ["//a", "/1robot", "/robot a", "/r*"])
def test_bad_namespaces_are_input_errors(bad):
    with pytest.raises(InputError):
        valid_namespace(bad)


def test_namespaces_are_normalised():
    assert valid_namespace("robot_a/") == "/robot_a"
    assert valid_namespace("/") == "/"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--ros-distro", "kinetic"], "--ros-distro must be humble or jazzy"),
        (["--namespace", "/bad ns"], "is not a ROS namespace"),
        (["--node-name", "9lives"], "is not a ROS node name"),
        (["--domain-id", "999"], "232"),
    ],
)
def test_bad_bridge_options_exit_2_with_a_message(capsys, args, needle):
    from robethichor.cli import main

    code = main(["ros-bridge", "--router", "tcp/127.0.0.1:9", *args])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and "Traceback" not in err
