"""Robot identities, the trust folder, and the primitives of the authenticated handshake.

Every primitive comes from the ``cryptography`` package; this module only
chooses them and fixes how bytes are laid out:

* a robot's long-term identity is an Ed25519 key pair. The private key is a
  PKCS#8 PEM file (mode 0600); the public key is one text line a fleet
  operator can hand around, ``robethichor-ed25519 <name> <base64 key>``, which
  binds the key to exactly one robot name;
* an agent trusts the robots whose public-key files are in its trust folder
  (``--trust DIR``). A folder rather than a fleet CA: nothing to run, nothing
  that expires silently, and revoking a robot is deleting one file. Several
  files may name the same robot (two keys during a rotation); two robots may
  not share a key;
* a session's keys come from an ephemeral X25519 exchange whose public halves
  travel in the signed HELLOs; HKDF-SHA256, salted with the hash of both HELLO
  bodies, turns the shared secret into one HMAC-SHA256 key per direction, and
  a third, the *ticket* the next HELLO between the two robots carries
  (``_admission``).

Frames on the wire are laid out by the one codec, ``_frames``: the two HELLOs
signed with the sender's identity, the turns and the REVEAL MAC'd with the
session key of their direction. The MAC of a binary turn covers
``_wire.turn_prefix(session, sender, receiver) + turn`` (the names are bound
by the MAC, not sent: the receiver fills in its own view of them, so a frame
moved to another session or direction never verifies); the MAC of a JSON
envelope covers its body, which names them. The two MAC'd inputs cannot
collide: a JSON body starts with ``{``, a turn prefix with ``robethichor-turn``.
"""

from __future__ import annotations

import base64
import os
import stat
from collections import OrderedDict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from cryptography.exceptions import InvalidSignature, InvalidTag
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives import hmac as crypto_hmac
from cryptography.hazmat.primitives.asymmetric.ed25519 import (
    Ed25519PrivateKey,
    Ed25519PublicKey,
)
from cryptography.hazmat.primitives.asymmetric.x25519 import X25519PrivateKey, X25519PublicKey
from cryptography.hazmat.primitives.kdf.hkdf import HKDF

from robethichor._errors import InputError

from ._frames import SIGNATURE_BYTES, TAG_BYTES, FrameKind
from ._wire import DropReason, WireKind, decode_turn

__all__ = [
    "SIGNATURE_BYTES",
    "TAG_BYTES",
    "peek_turn",
    "Identity",
    "MacKey",
    "SessionAuth",
    "TrustStore",
    "derive_keys",
    "ephemeral_key",
    "ephemeral_public",
    "mac",
    "mac_ok",
    "new_identity",
    "public_line",
]

_PUBLIC_PREFIX = "robethichor-ed25519"
_KDF_INFO = b"robethichor session keys v1"


@dataclass(frozen=True)
class Identity:
    """A robot's name and its long-term Ed25519 private key."""

    name: str
    key: Ed25519PrivateKey

    @property
    def public(self) -> Ed25519PublicKey:
        return self.key.public_key()

    def sign(self, data: bytes) -> bytes:
        return self.key.sign(data)

    @classmethod
    def load(cls, path: Path, *, name: str) -> Identity:
        """The private key in ``path`` (PEM, PKCS#8) as robot ``name``'s identity."""
        try:
            data = Path(path).read_bytes()
        except OSError as error:
            raise InputError(f"cannot read the identity: {error.strerror}", source=path) from None
        try:
            key = serialization.load_pem_private_key(data, password=None)
        except (ValueError, TypeError):
            raise InputError("not an unencrypted PEM private key "
                             "(make one with `robethichor identity new`)", source=path) from None
        if not isinstance(key, Ed25519PrivateKey):
            raise InputError("the identity must be an Ed25519 key", source=path)
        return cls(name, key)


def public_line(name: str, key: Ed25519PublicKey) -> str:
    """The one-line public-key file content for robot ``name``."""
    raw = key.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return f"{_PUBLIC_PREFIX} {name} {base64.b64encode(raw).decode()}\n"


def new_identity(name: str, folder: Path) -> tuple[Path, Path]:
    """Write ``NAME.key`` (0600) and ``NAME.pub`` into ``folder``; refuse to overwrite.

    A folder that does not exist yet is made 0700.
    """
    folder = Path(folder)
    if not folder.exists():
        folder.mkdir(parents=True, mode=0o700)  # a new folder holding a secret: private
    key_path, pub_path = folder / f"{name}.key", folder / f"{name}.pub"
    for path in (key_path, pub_path):
        if path.exists():
            raise InputError("already exists; remove it first to make a new key", source=path)
    key = Ed25519PrivateKey.generate()
    pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                            serialization.NoEncryption())
    fd = os.open(key_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as out:
        out.write(pem)
    pub_path.write_text(public_line(name, key.public_key()), encoding="utf-8")
    return key_path, pub_path


def readable_by_others(path: Path) -> bool:
    """Whether group or others may read ``path`` (a secret file should be 0600)."""
    try:
        return bool(Path(path).stat().st_mode & (stat.S_IRGRP | stat.S_IROTH))
    except OSError:
        return False


class TrustStore:
    """The robots this agent negotiates with: name -> the public keys bound to it."""

    #: Signatures already verified, kept so a replayed HELLO costs no second check.
    _CACHE = 4096

    def __init__(self, keys: Mapping[str, Iterable[Ed25519PublicKey]]) -> None:
        self._keys = {name: tuple(found) for name, found in keys.items()}
        self._verified: OrderedDict[tuple[str, bytes, bytes], None] = OrderedDict()

    def keys(self, name: str) -> tuple[Ed25519PublicKey, ...]:
        return self._keys.get(name, ())

    def names(self) -> list[str]:
        return sorted(self._keys)

    def __contains__(self, name: object) -> bool:
        return name in self._keys

    def verify(self, name: str, signature: bytes, data: bytes) -> bool:
        """Whether one of ``name``'s keys signed ``data``."""
        memo = (name, bytes(signature), bytes(data))
        if memo in self._verified:
            return True
        for key in self._keys.get(name, ()):
            try:
                key.verify(signature, data)
            except InvalidSignature:
                continue
            self._verified[memo] = None
            while len(self._verified) > self._CACHE:
                self._verified.popitem(last=False)
            return True
        return False

    @classmethod
    def load(cls, folder: Path) -> TrustStore:
        """Every ``*.pub`` file in ``folder``; a malformed one is an error naming it."""
        from robethichor.transport._wire import valid_name

        folder = Path(folder)
        if not folder.is_dir():
            raise InputError("the trust folder does not exist or is not a folder", source=folder)
        keys: dict[str, list[Ed25519PublicKey]] = {}
        owner: dict[bytes, str] = {}
        for path in sorted(folder.glob("*.pub")):
            try:
                text = path.read_text(encoding="utf-8")
            except (OSError, UnicodeDecodeError) as error:
                raise InputError(f"cannot read the public key: {error}", source=path) from None
            lines = [line for line in text.splitlines() if line.strip()]
            if len(lines) != 1:
                raise InputError("a public-key file holds exactly one line", source=path)
            parts = lines[0].split()
            if len(parts) != 3 or parts[0] != _PUBLIC_PREFIX:
                raise InputError(f"expected '{_PUBLIC_PREFIX} NAME BASE64KEY'", source=path)
            name = parts[1]
            if not valid_name(name):
                raise InputError("the robot name must match [A-Za-z0-9_.-]{1,64}",
                                 source=path, term=name)
            try:
                raw = base64.b64decode(parts[2], validate=True)
                key = Ed25519PublicKey.from_public_bytes(raw)
            except ValueError:
                raise InputError("not a base64 Ed25519 public key", source=path,
                                 term=parts[2]) from None
            if owner.get(raw, name) != name:
                raise InputError(f"this key is already bound to {owner[raw]!r}", source=path,
                                 term=name)
            owner[raw] = name
            keys.setdefault(name, []).append(key)
        return cls(keys)


@dataclass(frozen=True)
class SessionAuth:
    """What one session needs to authenticate: our identity and the peer's trusted keys."""

    identity: Identity
    trust: TrustStore

    def verify_peer(self, peer: str, signature: bytes, data: bytes) -> bool:
        return self.trust.verify(peer, signature, data)


def ephemeral_key(seed: bytes | None = None) -> X25519PrivateKey:
    """A fresh X25519 key (from 32 given bytes, for seeded simulations)."""
    if seed is None:
        return X25519PrivateKey.generate()
    return X25519PrivateKey.from_private_bytes(seed)


def ephemeral_public(key: X25519PrivateKey) -> bytes:
    return key.public_key().public_bytes(serialization.Encoding.Raw,
                                         serialization.PublicFormat.Raw)


def derive_keys(
    key: X25519PrivateKey, peer_public: bytes, transcript: bytes
) -> tuple[bytes, bytes, bytes]:
    """``(initiator->responder, responder->initiator, ticket)`` keys for one session.

    ``transcript`` is the SHA-256 of both HELLO bodies: the keys exist only for
    this exchange, so a MAC from another session (an old capture, a replay after
    a restart) never verifies. The ticket key is the HKDF output's third block
    (the first two are the same whatever the length asked for), used only on the
    robots' next HELLO (``_admission``), never on this session's frames.
    """
    shared = key.exchange(X25519PublicKey.from_public_bytes(peer_public))
    okm = HKDF(algorithm=hashes.SHA256(), length=96, salt=transcript, info=_KDF_INFO).derive(shared)
    return okm[:32], okm[32:64], okm[64:]


class MacKey:
    """An HMAC-SHA256 key, keyed once: each tag starts from a copy of the keyed state.

    ``prefix`` is absorbed once, at creation: every tag then covers
    ``prefix + data``, at no cost per message. A turn frame uses it to bind
    the session, sender and receiver without sending them (``_wire.turn_prefix``).
    """

    __slots__ = ("_keyed",)

    def __init__(self, key: bytes, prefix: bytes = b"") -> None:
        self._keyed = crypto_hmac.HMAC(key, hashes.SHA256())
        if prefix:
            self._keyed.update(prefix)

    def tag(self, data: bytes) -> bytes:
        h = self._keyed.copy()
        h.update(data)
        return h.finalize()

    def check(self, data: bytes, tag: bytes) -> bool:
        h = self._keyed.copy()
        h.update(data)
        try:
            h.verify(tag)
            return True
        except (InvalidSignature, InvalidTag):
            return False


def mac(key: bytes, data: bytes) -> bytes:
    return MacKey(key).tag(data)


def mac_ok(key: bytes, data: bytes, tag: bytes) -> bool:
    return MacKey(key).check(data, tag)


def peek_turn(frame: bytes) -> tuple[WireKind, int] | None:
    """The kind and turn number a keyless observer reads in a turn frame (``b"P"``).

    Turns are authenticated, not encrypted: this is what a capture on the
    network shows (tests watch a negotiation's progress with it).
    """
    if frame[:1] != bytes((FrameKind.TURN,)):
        return None
    opened = decode_turn(bytes(frame[1 + TAG_BYTES:]))
    return None if isinstance(opened, DropReason) else (opened[0], opened[1])
