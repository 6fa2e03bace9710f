"""Signed vehicle images (MCUboot format): export a policy, inspect bytes."""

from __future__ import annotations

import os
from typing import Any, Optional, Union

import numpy as np

from . import _native

PathLike = Union[str, "os.PathLike[str]"]


def export(
    policy: Any,
    key_file: PathLike,
    *,
    style: str = "custom",
    sequence: int = 0,
    version: str = "0.0.0+0",
    reward: Optional[Any] = None,
    path: Optional[PathLike] = None,
) -> bytes:
    """Pack, sign and return the MCUboot image of a highway policy (5000 actions).

    Args:
        key_file: the secret key, PKCS#8 PEM (``hwirl keygen`` or ``imgtool keygen -t ed25519``).
        style: the style name in the payload (1..16 printable ASCII characters).
        sequence: the sequence number, stored as the MCUboot security counter
            (0..4294967295; the firmware boots the valid image with the highest).
        version: the MCUboot image version, ``MAJOR.MINOR.REVISION+BUILD``.
        reward: optional reward over the 25000 pairs, stored quantized.
        path: also write the image there.
    """
    from . import _actions

    table = _actions("policy", policy, 5000)
    r = None
    if reward is not None:
        from . import _vector

        r = _vector("reward", reward, 25000)
    data = _native.export_image(table, os.fspath(key_file), str(style), sequence, str(version), r)
    if path is not None:
        with open(path, "wb") as f:
            f.write(data)
    return data


def inspect(data: Union[bytes, bytearray, memoryview], public_key_file: Optional[PathLike] = None) -> dict[str, Any]:
    """What an image holds (the same record as ``hwirl inspect --json``): the MCUboot
    ``header`` (version, sequence, hash, ...), the ``payload`` (style, sections),
    ``summary``, ``valid`` and ``error``; the signature is checked against
    ``public_key_file`` (PEM) when given."""
    key = None if public_key_file is None else os.fspath(public_key_file)
    return _native.inspect(bytes(data), key)
