"""Where the commands write: one atomic file writer and one claim on an output folder.

Every command that writes a set of files into a folder (identify, diagnose, demo, synth) does::

    with claim(args.out, "identify", force=args.force, expected=["fit.json", ...]) as out:
        ...                                  # the work; files go into out.staging
        out.publish()                        # all of them into the folder, the index file last

The rules, enforced here once instead of in each command:

- A folder that holds a data set (a ``dataset.toml``) never receives outputs; only synth
  writes one, and it never replaces a set it did not make.
- Each command owns its own files (``OWNED``), recorded after each run in a hidden
  manifest ``.werofi-<command>.json`` with their SHA-256. Without ``force`` an earlier
  output of the command is refused; with ``force`` the command replaces (and removes
  stale ones of) exactly the files its manifest lists, unchanged since. A file it did not
  write (a user's, another command's, or one edited since) is never replaced.
- One run per command and folder at a time: ``fcntl.flock`` on ``.werofi-<command>.lock``,
  held for the whole run. flock rather than an O_EXCL lock file because the kernel drops
  it when the process dies, even by SIGKILL, so a crash never leaves the folder "in use".
- Until ``publish()`` nothing is visible: the files are written into a private staging
  folder inside the output folder (same file system, so each move is one rename). A run
  that fails or is interrupted removes its staging folder, its lock file and the output
  folder when it created it and it is still empty.

``files`` holds the atomic writer (``write_atomic``, ``atomic_path``) and the checks of a
single output file or folder; ``claims`` the claim. Import the names from here.
"""

from werofi_cg.outputs.claims import OWNED, FolderBusyError, OutputClaim, claim
from werofi_cg.outputs.files import (
    DATASET_MANIFEST,
    OutputError,
    atomic_path,
    check_file,
    check_folder,
    note_published,
    published,
    write_atomic,
)

__all__ = ["DATASET_MANIFEST", "OWNED", "FolderBusyError", "OutputClaim", "OutputError", "atomic_path"]
__all__ += ["check_file", "check_folder", "claim", "note_published", "published", "write_atomic"]
