"""Hundreds of mutated case files: each gives clear error lines naming the file, never a traceback."""

import copy
import random
import re
from pathlib import Path

import yaml

from bench.cli import main

ROOT = Path(__file__).resolve().parents[2]
BASE = yaml.safe_load((ROOT / "testcases" / "roll_lqg.yaml").read_text())
BASE["plant"] = {"python": "quadrotor"}  # the FMU is exercised elsewhere; keep the fuzz fast
BASE["controller"] = str(ROOT / "testcases" / BASE["controller"])

WRONG_VALUES = ["text", [1, 2], {"a": 1}, None, 1e308, -1, -1e9, True, "", "1 m", 0]


def _mutations(rng: random.Random, n: int):
    """Structured mutations of the base case (seeded: the same list every run)."""
    paths = []

    def walk(d, prefix):
        for k, v in d.items():
            paths.append(prefix + (k,))
            if isinstance(v, dict):
                walk(v, prefix + (k,))

    walk(BASE, ())
    out = []
    for i in range(n):
        doc = copy.deepcopy(BASE)
        path = rng.choice(paths)
        parent = doc
        for k in path[:-1]:
            parent = parent[k]
        op = rng.choice(["delete", "wrong", "unknown", "typo"])
        if op == "delete":
            del parent[path[-1]]
        elif op == "wrong":
            parent[path[-1]] = rng.choice(WRONG_VALUES)
        elif op == "unknown":
            parent["extra_" + str(i)] = 1
        else:
            parent[path[-1] + "x"] = parent.pop(path[-1])
        out.append(yaml.safe_dump(doc))
    return out


RAW = [
    "", "   \n", "---\n...\n", "[1, 2, 3]\n", "just a string\n", "name: [unclosed\n", "a: b: c\n",
    "\x00\x01\x02binary", "name: x\nname: y\n", "- - -\n", "{{{{", "axis: roll\n" * 3,
]


def _cases():
    rng = random.Random(20261214)
    texts = _mutations(rng, 300) + RAW
    return list(enumerate(texts))


def test_hundreds_of_mutations_give_clear_errors(tmp_path, capsys):
    failures = []
    n_errors = 0
    for i, text in _cases():
        p = tmp_path / f"case_{i}.yaml"
        if text.startswith("\x00"):
            p.write_bytes(text.encode("latin-1"))
        else:
            p.write_text(text)
        code = main(["run", "--check", str(p)])
        out = capsys.readouterr()
        if "Traceback" in out.err or "Traceback" in out.out:
            failures.append((i, "traceback", out.err[-300:]))
        elif code == 2:
            n_errors += 1
            first = out.err.strip().splitlines()[0]
            if str(p) not in first and f"case_{i}" not in out.err:
                failures.append((i, "error does not name the file", first))
            for line in out.err.strip().splitlines()[1:]:
                # multi-problem reports list one problem a line, each with its location
                if not re.match(r"\s+- .*case_\d+\.yaml", line):
                    failures.append((i, "problem line without location", line))
        elif code != 0:
            failures.append((i, f"exit code {code}", out.err[-300:]))
    assert not failures, failures[:5]
    assert n_errors > 200  # most mutations are invalid and must be refused
