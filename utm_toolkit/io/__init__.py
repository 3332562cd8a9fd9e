"""utm_toolkit.io: the one layer every input is read through and every output written by.

Inputs (:mod:`.inputs`): regular files only, a size cap per kind, UTF-8 text, YAML without
alias bombs, JSON and YAML with bounded nesting, CSV with bounded rows and fields, paths
confined to a folder, numbers finite and within the documented limits (:mod:`.limits`), a
memory estimate before every large allocation (:func:`check_memory`). Outputs
(:mod:`.outputs`): output paths checked before the work, every file written to a temporary
name and renamed, write failures as one line.

``README.md`` beside this file documents the API and the limits for loader authors.
"""

from __future__ import annotations

from .inputs import (
    DEFAULT_MAX_BYTES,
    MAX_BYTES,
    check_file,
    check_number,
    confine,
    decode_text,
    human_bytes,
    load_json,
    load_yaml,
    open_file,
    parse_json,
    parse_yaml,
    read_bytes,
    read_csv,
    read_text,
    shown,
)
from .limits import check_memory, memory_budget
from .outputs import (
    atomic_open,
    atomic_path,
    atomic_write,
    check_output_dir,
    check_output_file,
    remove_temp_files,
)

__all__ = [
    "DEFAULT_MAX_BYTES", "MAX_BYTES", "atomic_open", "atomic_path", "atomic_write",
    "check_file", "check_memory", "check_number", "check_output_dir", "check_output_file",
    "confine", "decode_text", "human_bytes", "load_json", "load_yaml", "memory_budget",
    "open_file", "parse_json", "parse_yaml", "read_bytes", "read_csv", "read_text",
    "remove_temp_files", "shown",
]
