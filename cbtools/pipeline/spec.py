"""Pipeline files: parse, validate, apply --set overrides, resolve stage references."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cbtools.errors import BadInput

_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")


@dataclass
class StageEntry:
    name: str
    command: str
    inputs: list[str] = field(default_factory=list)
    params: dict = field(default_factory=dict)
    seed: int | None = None
    output: str = ""

    @property
    def output_name(self) -> str:
        return self.output or f"{self.name}.mcap"


@dataclass
class Pipeline:
    path: Path
    stages: list[StageEntry]
    description: str = ""


def load_pipeline(path: Path, overrides: list[str] = ()) -> Pipeline:
    if not path.is_file():
        raise BadInput(f"{path}: no such pipeline file")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise BadInput(f"{path}: not valid TOML ({exc})") from None
    raw = data.get("stage")
    if not isinstance(raw, list) or not raw:
        raise BadInput(f"{path}: expected one or more [[stage]] tables")
    stages: list[StageEntry] = []
    for i, entry in enumerate(raw):
        where = f"{path}: stage {i + 1}"
        unknown = set(entry) - {"name", "command", "inputs", "params", "seed", "output"}
        if unknown:
            raise BadInput(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        if "command" not in entry:
            raise BadInput(f"{where}: missing 'command'")
        name = entry.get("name", entry["command"])
        if not _NAME.match(name) or any(s.name == name for s in stages):
            raise BadInput(f"{where}: name '{name}' must be unique and a plain word")
        inputs = entry.get("inputs", [])
        if isinstance(inputs, str):
            inputs = [inputs]
        for ref in inputs:
            if ref.startswith("@") and not any(s.name == ref[1:] for s in stages):
                raise BadInput(f"{where} ({name}): input '{ref}' names no earlier stage")
        stages.append(StageEntry(name, entry["command"], list(inputs),
                                 dict(entry.get("params", {})), entry.get("seed"),
                                 entry.get("output", "")))
    for item in overrides:
        _apply_override(path, stages, item)
    return Pipeline(path, stages, data.get("description", ""))


def _apply_override(path: Path, stages: list[StageEntry], item: str) -> None:
    m = re.match(r"^([^.=]+)\.([^=]+)=(.*)$", item)
    if not m:
        raise BadInput(f"--set '{item}': expected STAGE.KEY=VALUE")
    name, key, text = m.groups()
    target = next((s for s in stages if s.name == name), None)
    if target is None:
        raise BadInput(f"--set '{item}': {path} has no stage '{name}'; it has "
                       f"{', '.join(s.name for s in stages)}")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    if key == "seed":
        target.seed = int(value)
    else:
        target.params[key] = value
