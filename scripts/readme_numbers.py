"""Regenerate the README's table and figures of `sparedof paper` from a real run.

    python scripts/readme_numbers.py           # run `sparedof paper`, rewrite the README block
                                               # and docs/img/fig2.png, fig3.png
    python scripts/readme_numbers.py --check   # run it, exit 1 if the README's numbers differ

The block sits between ``<!-- paper-table -->`` and ``<!-- /paper-table -->`` in
README.md: the table the command prints and its last line (the total wall time the
user sees, and the simulations' share of it), and the machine's cores and load
average while it ran. With ``--check`` the wall-time and machine lines are not
compared (they vary from run to run and with the machine's load), and neither is the
value of case 1's final θ₃: with nothing spared, θ₃ drifts in the null direction
wherever round-off takes it (0.0448 rad on one install, 0.1158 on another, the same
code). What the table says of it is checked instead: it ends at least
``CASE1_AWAY_RAD`` from the goal.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BEGIN, END = "<!-- paper-table -->", "<!-- /paper-table -->"


def paper_output(figures: Path | None = None) -> str:
    """The table and the total line that `sparedof paper` prints; its fig2.png and
    fig3.png copied into ``figures`` if given."""
    import shutil

    with tempfile.TemporaryDirectory() as out:
        text = subprocess.run(
            [sys.executable, "-m", "sparedof.cli", "paper", "--out", out],
            cwd=ROOT,
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        for name in ("fig2.png", "fig3.png") if figures is not None else ():
            shutil.copy(Path(out) / name, figures / name)
    import os

    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith("case1"))
    table = [line for line in lines[start:] if not line.startswith("wrote ")]
    load = os.getloadavg()[0]
    table.append(f"(machine: {os.cpu_count()} cores, load average {load:.1f} during the run)")
    return "\n".join(table).rstrip() + "\n"


def block(output: str) -> str:
    return f"{BEGIN}\n```\n{output}```\n{END}"


#: Case 1's final θ₃ must end at least this far from the goal, rad (case 2 ends
#: within 0.01 of it; case 1 has no room to move it).
CASE1_AWAY_RAD = 0.5
THETA3 = re.compile(r"^final theta3 \(rad\)\s+(\S+) \(goal (\S+)\)(.*)$")


def _comparable(text: str) -> str:
    """The table without its wall times and machine line, and case 1's final θ₃ as
    whether it stayed away from the goal (module docstring)."""
    skip = ("wall time", "(machine: ")
    lines = []
    for line in text.splitlines():
        if any(k in line for k in skip):
            continue
        found = THETA3.match(line)
        if found is not None:
            away = abs(float(found.group(1)) - float(found.group(2))) >= CASE1_AWAY_RAD
            line = f"final theta3 (rad) case 1 away from the goal: {away};{found.group(3)}"
        lines.append(line)
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    readme = README.read_text()
    pattern = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pattern.search(readme):
        print(f"README.md has no {BEGIN} ... {END} block", file=sys.stderr)
        return 2
    check = "--check" in argv
    new = block(paper_output(None if check else ROOT / "docs" / "img"))
    if check:
        old = pattern.search(readme).group(0)  # type: ignore[union-attr]
        if _comparable(old) != _comparable(new):
            print("README.md's table differs from a run of `sparedof paper`:\n" + new)
            return 1
        print(
            "README.md's table matches a run of `sparedof paper` "
            "(wall times and the value of case 1's θ₃ not compared)"
        )
        return 0
    README.write_text(pattern.sub(lambda _: new, readme))
    print(f"rewrote the table in {README}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
