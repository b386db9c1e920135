"""Which MCAP files make up a bag: one file, a list, or a rosbag2 folder (its metadata.yaml's files).

A rosbag2 folder's `metadata.yaml` lists its files (`relative_file_paths`, in split order); those are
read, and only those: an `.mcap` file in the folder that metadata does not list is named, not joined
(a copy, another recording). Without metadata.yaml (a recorder that died before writing it) every
`*.mcap` file is read in split order (`name_0.mcap`, `name_1.mcap`, …). A metadata.yaml that is not
rosbag2 metadata is said to be so, and the folder is then read as if it had none.
"""
from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from pathlib import Path

from .bag_errors import BagError, BagWarning

METADATA = "metadata.yaml"


def bag_files(path: str | Path | Sequence[str | Path]) -> list[Path]:
    """The MCAP files of a bag: one file, a list, or a rosbag2 directory's files in split order.

    What is odd about a folder (unlisted or missing files, unreadable metadata) is warned (BagWarning).
    """
    files, notes = bag_files_and_notes(path)
    for note in notes:
        warnings.warn(BagWarning(note), stacklevel=2)
    return files


def bag_files_and_notes(path: str | Path | Sequence[str | Path]) -> tuple[list[Path], list[str]]:
    """bag_files, and what is odd about the folder as messages (instead of warnings)."""
    if not isinstance(path, (str, Path)):
        files = [Path(f) for f in path]
        if not files:
            raise BagError("no bag files given")
        return files, []
    if str(path) == "":
        raise BagError("the bag path is empty; give a .mcap file or a rosbag2 bag directory")
    p = Path(path)
    if p.is_dir():
        return _folder_files(p)
    if not p.exists():
        raise BagError(f"{p}: no such bag file or directory")
    return [p], []


def _split_order(f: Path) -> tuple[int, str]:
    m = re.search(r"_(\d+)$", f.stem)
    return (int(m.group(1)) if m else -1, f.name)


def _folder_files(folder: Path) -> tuple[list[Path], list[str]]:
    present = sorted(folder.glob("*.mcap"), key=_split_order)
    notes: list[str] = []
    listed = None
    if (folder / METADATA).exists():
        listed, problem = _listed_files(folder / METADATA)
        if problem:
            notes.append(f"{folder / METADATA} is not rosbag2 metadata ({problem}); reading every .mcap file "
                         f"in the folder in split order")
    if listed is None:
        if not present:
            raise BagError(f"{folder}: bag directory holds no .mcap files")
        return present, notes
    files = [folder / name for name in listed if (folder / name).is_file()]
    missing = [name for name in listed if not (folder / name).is_file()]
    unlisted = [f.name for f in present if f.name not in set(listed)]
    if missing:
        notes.append(f"{folder}: {', '.join(missing)} listed in {METADATA} but not in the folder")
    if unlisted:
        notes.append(f"{folder}: {', '.join(unlisted)} not listed in {METADATA}, so not read (give the file "
                     f"itself to read it)")
    if not files:
        if not present:
            raise BagError(f"{folder}: none of the files {METADATA} lists ({', '.join(listed) or 'none'}) is "
                           f"in the folder, and it holds no .mcap files")
        notes.append(f"{folder}: none of the files {METADATA} lists is in the folder; reading every .mcap "
                     f"file in split order instead")
        return present, notes
    return files, notes


def _listed_files(metadata: Path) -> tuple[list[str] | None, str]:
    """(relative_file_paths, '') from rosbag2 metadata, or (None, what is wrong)."""
    import yaml

    try:
        doc = yaml.safe_load(metadata.read_text(encoding="utf-8"))
    except (OSError, UnicodeError) as exc:
        return None, f"cannot read it: {exc}"
    except yaml.YAMLError as exc:
        return None, f"not YAML: {str(exc).splitlines()[0]}"
    except Exception as exc:  # noqa: BLE001 - a YAML value that does not construct (a bad date, …)
        return None, f"not readable YAML: {exc}"
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        return None, "no rosbag2_bagfile_information mapping"
    names = info.get("relative_file_paths")
    if not isinstance(names, list) or not all(isinstance(n, str) and n for n in names):
        return None, "rosbag2_bagfile_information.relative_file_paths is not a list of file names"
    return [Path(n).name for n in names], ""
