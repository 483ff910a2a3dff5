"""The password files of a deployment: the router's usrpwd dictionary and one file per user."""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Iterable

from ..errors import ZenohConfigError
from ..keys import NAME_PATTERN
from .grants import DEFAULT_USERS


def dictionary_users(path: str | os.PathLike[str]) -> set[str]:
    """The user names of a usrpwd dictionary file (``user:password`` lines)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ZenohConfigError(f"cannot read zenoh user dictionary {os.fspath(path)!r}: {exc}") from None
    return {line.split(":", 1)[0].strip() for line in text.splitlines() if ":" in line}


def write_credentials(folder: str | os.PathLike[str],
                      users: Iterable[str] = DEFAULT_USERS) -> dict[str, Path]:
    """Make a random password for each user name; write the router's dictionary and one file per user.

    Writes ``<folder>/dictionary`` (``user:password`` lines, for the router
    only) and ``<folder>/<user>.password`` (for ``--password-file``), all mode
    0600, refusing to overwrite.  Returns ``{"dictionary": path, user: path...}``.
    """
    users = sorted(set(users))
    if not users:
        raise ZenohConfigError("no user names given")
    for user in users:
        if not isinstance(user, str) or NAME_PATTERN.fullmatch(user) is None or user == "dictionary":
            raise ZenohConfigError(f"invalid user name {user!r}: expected 1..64 characters of [A-Za-z0-9_-]")
    folder = Path(folder)
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    passwords = {user: secrets.token_urlsafe(24) for user in users}
    files = {"dictionary": folder / "dictionary", **{u: folder / f"{u}.password" for u in passwords}}
    existing = [str(path) for path in files.values() if path.exists()]
    if existing:
        raise ZenohConfigError(f"refusing to overwrite {', '.join(existing)}")
    contents = {"dictionary": "".join(f"{u}:{p}\n" for u, p in passwords.items()),
                **{u: p + "\n" for u, p in passwords.items()}}
    for name, path in files.items():
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except OSError as exc:
            raise ZenohConfigError(f"cannot create {path}: {exc}") from None
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(contents[name])
    return files
