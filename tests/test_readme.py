"""The README's commands and snippets, as a newcomer pastes them: every Python snippet runs on the
CPU (its scene's horizon and its grid cut down, nothing else changed), and every `gbe-warp`
command line names a verb and flags that exist."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from gbe_warp import cli

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")
SNIPPETS = re.findall(r"```python\n(.*?)```", README, flags=re.S)
COMMANDS = [line.split("#")[0].strip() for line in re.findall(r"^ {4}(?:python3 -m pip .*?&& )?(gbe-warp .*)$",
                                                                  README, flags=re.M)]
#: Smaller sizes, by exact text, so that each snippet runs in seconds: (old, new).
SMALLER = [('gbe.load_scene("scenes/dubins.toml")', 'gbe.load_scene("scenes/dubins.toml", horizon=2)'),
           ('gbe.load_scene("scenes/river_crossing.toml")', 'gbe.load_scene("scenes/river_crossing.toml", horizon=3)'),
           ("points=[201, 201]", "points=[21, 21]"), ("horizon=100", "horizon=3")]


def test_the_readme_has_snippets_and_commands():
    assert len(SNIPPETS) >= 2 and len(COMMANDS) >= 6


@pytest.mark.parametrize("index", range(len(SNIPPETS)))
def test_every_python_snippet_runs_on_the_cpu(index, tmp_path):
    code = SNIPPETS[index]
    for old, new in SMALLER:
        code = code.replace(old, new)
    code = code.replace('"scenes/', f'"{ROOT}/scenes/')  # run in a scratch folder: files land there
    assert code.count("horizon=") >= 1 or "load_scene" in code, "the snippet would run at full size"
    script = tmp_path / f"snippet_{index}.py"  # Warp compiles @wp.func from files
    script.write_text(code + "\nprint('snippet ran on', solution.device)\n")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600,
                          env={**__import__("os").environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "snippet ran on" in proc.stdout and "Traceback" not in proc.stderr


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_line_names_real_flags(command):
    words = shlex.split(command)
    verb = words[1]
    assert verb in ("solve", "scenes", "view", "bench", "reproduce"), command
    if verb in ("bench", "reproduce"):
        return  # the checkout's tools: their own tests cover their flags
    parser = cli.build_parser(verb)
    sub = next(a for a in parser._actions if a.dest == "command").choices[verb]
    flags = {option for action in sub._actions for option in action.option_strings}
    for word in words[2:]:
        if word.startswith("-"):
            assert word.split("=")[0] in flags, f"{command}: {word} is not an option of `gbe-warp {verb}`"
