"""Where the bundled scenes live, and how a command-line SCENE argument becomes a file.

Bundled scenes are found, in order, in `gbe_warp/scenes/` (an installed wheel ships them there
as package data) and in `<checkout>/scenes/` (a source checkout or an editable install)."""

from __future__ import annotations

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]
from dataclasses import dataclass
from pathlib import Path

from .errors import SceneError

_PACKAGE_DIR = Path(__file__).resolve().parent


def bundled_scene_dirs() -> list[Path]:
    """Folders that hold bundled scenes, most specific first (only those that exist)."""
    candidates = [_PACKAGE_DIR / "scenes", _PACKAGE_DIR.parent / "scenes"]
    try:  # an install that maps `gbe_warp.scenes` somewhere else (package-dir)
        from importlib import resources

        candidates.append(Path(str(resources.files("gbe_warp.scenes"))))
    except Exception:  # noqa: BLE001 - not installed that way: nothing to add
        pass
    out: list[Path] = []
    for c in candidates:
        if c.is_dir() and any(c.glob("*.toml")) and c.resolve() not in [o.resolve() for o in out]:
            out.append(c)
    return out


def bundled_scenes() -> dict[str, Path]:
    """Bundled scene name (file stem) -> path, sorted by name; earlier folders win."""
    found: dict[str, Path] = {}
    for folder in bundled_scene_dirs():
        for path in sorted(folder.glob("*.toml")):
            found.setdefault(path.stem, path)
    return dict(sorted(found.items()))


@dataclass(frozen=True)
class SceneEntry:
    name: str
    path: Path
    description: str


def describe_bundled() -> list[SceneEntry]:
    """Each bundled scene with the first line of its `description` (read without solving)."""
    entries = []
    for name, path in bundled_scenes().items():
        try:
            with open(path, "rb") as f:
                data = tomllib.load(f)
            text = str(data.get("description", "")).strip().splitlines()
            description = text[0] if text else ""
        except (OSError, tomllib.TOMLDecodeError) as exc:
            description = f"(unreadable: {exc})"
        entries.append(SceneEntry(name, path, description))
    return entries


def resolve_scene(argument: str) -> Path:
    """A path to an existing file, or the name of a bundled scene (`dubins` or `dubins.toml`)."""
    path = Path(argument)
    if path.is_file():
        return path
    if path.exists():
        raise SceneError(argument, "", "is not a file; expected a .toml scene file or a bundled scene name")
    if len(path.parts) == 1:
        name = path.stem if path.suffix == ".toml" else path.name
        scenes = bundled_scenes()
        if name in scenes:
            return scenes[name]
        names = ", ".join(scenes) or "none found"
        raise SceneError(argument, "", f"no such file, and no bundled scene of that name (bundled: {names})")
    raise SceneError(argument, "", "no such file")
