"""Where the commands write: one output discipline, enforced here once instead of in each command.

Every command that writes a set of files into a folder (identify, diagnose, design, demo,
synth) does::

    with claim(args.out, "identify", force=args.force, expected=["fit.json", ...]) as out:
        ...                                  # the work; files go into out.staging
        out.publish()                        # all of them into the folder, the index file last

a command that writes one file the user names (simulate, effect new) does
``claim_file(path, "simulate", force)`` before the work and ``publish_file(path, data)``
(or ``with publishing(path) as tmp:``) after it, and sweep, whose rows are written in
place to be resumable, holds a :class:`LiveClaim`. The rules:

- Nothing outside the output folder is ever touched. Every deletion, rename and creation
  goes through a descriptor of the folder and a plain file name (no ``/``, no ``..``),
  so no path or symbolic link in it leads out; the folder itself may be a link the user
  gave. Temporary, staging and lock files are created with ``O_EXCL``/``O_NOFOLLOW``
  under names no user would choose (``.werofi-*``), and a run only ever cleans its own
  command's staging folders, known by the mark file inside them.
- A folder that holds a data set (a ``dataset.toml``) never receives outputs, and synth
  never writes a data set into a folder holding another command's outputs.
- Each command owns its own files (``OWNED``), recorded after each run in a hidden
  manifest ``.werofi-<command>.json`` with their SHA-256; a manifest is believed only
  after it passed the checks of ownership.py. Without ``force`` an earlier output of the
  command is refused; with ``force`` the command replaces (and removes stale ones of)
  exactly the files its manifest lists, unchanged since. A file it did not write (a
  user's, another command's, one edited since, or one of a version before manifests) is
  never replaced, with or without ``force``.
- One run per command and folder (or file) at a time: ``flock`` on a lock file held for
  the whole run (locks.py); the other run exits 2 "in use".
- Until ``publish()`` nothing is visible: the files are written into a private staging
  folder inside the output folder (same file system, so each move is one rename). A run
  that fails or is interrupted removes its staging folder, its lock file and the output
  folder when it created it and it is still empty.
- An operating-system error a user's system causes (a full disk, ``ulimit -f``, a name
  over 255 bytes, no permission, a folder or FIFO where a file was meant) ends in one line
  (:func:`os_error_message`), and since every write is staged or atomic, nothing
  half-written is left.
"""

from werofi_cg.outputs.claims import OWNED, OutputClaim, claim
from werofi_cg.outputs.files import (
    DATASET_MANIFEST,
    OutputError,
    atomic_path,
    check_folder,
    note_published,
    os_error_message,
    published,
    write_atomic,
)
from werofi_cg.outputs.live import LiveClaim
from werofi_cg.outputs.locks import FolderBusyError, close_inherited
from werofi_cg.outputs.single import claim_file, publish_file, publishing

__all__ = ["DATASET_MANIFEST", "OWNED", "FolderBusyError", "LiveClaim", "OutputClaim", "OutputError"]
__all__ += ["atomic_path", "check_folder", "claim", "claim_file", "close_inherited", "note_published"]
__all__ += ["os_error_message", "publish_file", "published", "publishing", "write_atomic"]
