"""Small valid inputs of every bench file kind, the seeds the fuzz tests mutate."""

from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def write_yaml(path: Path, doc) -> Path:
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def base_case(tmp: Path, **changes) -> dict:
    """``testcases/roll_lqg.yaml`` on the Python plant, absolute paths, no log, 2 s."""
    doc = yaml.safe_load((ROOT / "testcases" / "roll_lqg.yaml").read_text())
    doc["plant"] = {"python": "quadrotor"}
    doc["controller"] = str(ROOT / "testcases" / doc["controller"])
    doc.update(record=False, duration_s=2.0)
    doc.update(changes)
    return doc


# -- seeds: one valid file of every kind, and how a bench command reads it ------------------------
# eq. (28) as a state-space card with the outputs the roll loop measures, and as a transfer
# function (one output: it loads, then the roll loop's wiring refuses it for lack of the rate)
SS_CARD = {"kind": "state_space", "name": "roll_axis", "input": "tau_x_cmd", "output": ["phi", "p"],
           "A": [[0, 1, 0], [0, 0, 1], [0, 0, -15.36]], "B": [[0], [0], [2687]],
           "C": [[1, 0, 0], [0, 1, 0]], "D": [[0], [0]],
           "effects": [{"name": "input_delay", "parameters": {"delay_s": 0.01}}]}
TF_CARD = {"kind": "transfer_function", "name": "roll_axis", "input": "tau_x_cmd",
           "output": "phi", "num": [2687.0], "den": [1.0, 15.36, 0.0, 0.0],
           "effects": [{"name": "actuator_lag", "parameters": {"cutoff_rad_s": 50.0}}]}


def seed_docs() -> dict[str, object]:
    """kind -> the parsed seed document (every shipped YAML kind)."""
    load = lambda rel: yaml.safe_load((ROOT / rel).read_text())  # noqa: E731
    return {
        "case": base_case(Path(".")),
        "controller": load("controllers/roll_lqg.yaml"),
        "system": load("testcases/systems/example.yaml"),
        "card": SS_CARD,
        "card_tf": TF_CARD,
        "vehicle": load("fmus/quadrotor/params.yaml"),
        "specs": load("testcases/specs.yaml"),
    }


def step_record_text(n: int = 1500, h: float = 0.002) -> str:
    """A clean step record: cmd steps to 0.1 at 0.5 s, y = a 15 rad/s lag 60 ms later (CSV)."""
    import math

    rows = ["time,cmd,y"]
    x = 0.0
    d = round(0.06 / h)
    cmd = [0.1 if i * h >= 0.5 else 0.0 for i in range(n)]
    for i in range(n):
        u = cmd[i - d] if i >= d else 0.0
        x += (1 - math.exp(-15 * h)) * (u - x)
        rows.append(f"{i * h:.6f},{cmd[i]:g},{x:.9g}")
    return "\n".join(rows) + "\n"


def command_for(kind: str, mutant: Path, folder: Path) -> list:
    """The bench command line that reads a file of ``kind`` (written at ``mutant``), with the
    other files it needs written into ``folder``."""
    (folder / "specs.yaml").exists() or (folder / "specs.yaml").write_text(
        (ROOT / "testcases" / "specs.yaml").read_text())
    case = folder / "case.yaml"
    if kind == "case":
        return ["run", "--check", mutant]
    if kind == "system":
        return ["sim", mutant, "-o", folder / "out.csv", "--stop-time", "0.02"]
    if kind == "csv":
        return ["identify", "delay", "--data", mutant, "--input", "cmd", "--output", "y"]
    if kind == "specs":
        write_yaml(case, base_case(folder))
        return ["run", "--check", case]
    plant = {"controller": {}, "card": {"plant": {"card": str(mutant)}},
             "card_tf": {"plant": {"card": str(mutant)}},
             "vehicle": {"plant": {"python": "quadrotor", "params": str(mutant)}}}[kind]
    if kind == "controller":
        plant = {"controller": str(mutant)}
    write_yaml(case, base_case(folder, **plant))
    return ["run", "--check", case]


# -- mutation -------------------------------------------------------------------------------------
WRONG_VALUES = ["text", [1, 2], {"a": 1}, None, True, "", 0, -1, -1e9, 1e308, -1e308, 1e-308,
                2**70, float("inf"), float("-inf"), float("nan"), "nul\x00byte", "x" * 20_000,
                "../../../tmp/outside", [[1e308]], {"": None}, "1e400", 1e15]


def _paths(doc, prefix=()):
    out = []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.append(prefix + (k,))
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out.append(prefix + (i,))
            out += _paths(v, prefix + (i,))
    return out


def mutate_doc(doc, rng):
    """One structured mutation of a parsed document (a deep copy): delete a key or item, put a
    wrong/huge/non-finite/hostile value, scale a number, add an unknown key, misspell a key, or
    blow a list up."""
    import copy

    doc = copy.deepcopy(doc)
    paths = _paths(doc)
    if not paths:
        return rng.choice(WRONG_VALUES)
    path = rng.choice(paths)
    parent = doc
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    op = rng.choice(["delete", "wrong", "wrong", "scale", "unknown", "typo", "grow"])
    if op == "delete":
        del parent[key]
    elif op == "wrong":
        parent[key] = rng.choice(WRONG_VALUES)
    elif op == "scale":
        v = parent[key]
        f = rng.choice([1e300, -1.0, 0.0, 1e-300, 1e6])
        parent[key] = v * f if isinstance(v, (int, float)) and not isinstance(v, bool) else f
    elif op == "unknown" and isinstance(parent, dict):
        parent[f"unknown_{rng.randrange(1000)}"] = 1
    elif op == "typo" and isinstance(parent, dict) and isinstance(key, str):
        parent[key + "x"] = parent.pop(key)
    elif op == "grow":
        parent[key] = [parent[key]] * 5000
    else:
        parent[key] = rng.choice(WRONG_VALUES)
    return doc


def dump(doc) -> str:
    """YAML text of a mutant (non-finite floats as .inf/.nan, NUL as an escape)."""
    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=False, width=200)


BOMB = "\n".join([f"bomb0: &b0 [{', '.join(['x'] * 9)}]"]
                 + [f"bomb{i}: &b{i} [{', '.join([f'*b{i - 1}'] * 9)}]" for i in range(1, 9)]) + "\n"


def mutate_text(text: str, rng) -> bytes:
    """One raw mutation of a file's text: flip bytes, drop/duplicate/truncate lines, add a tab,
    a control character, a stray quote, an alias bomb, or binary noise."""
    data = bytearray(text.encode())
    op = rng.choice(["flip", "drop_line", "dup_line", "truncate", "tab", "ctrl", "quote", "bomb",
                     "noise"])
    lines = text.splitlines(keepends=True)
    if op == "flip" and data:
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(data))
            data[i] ^= 1 << rng.randrange(8)
        return bytes(data)
    if op in ("drop_line", "dup_line") and lines:
        i = rng.randrange(len(lines))
        lines[i:i + 1] = [] if op == "drop_line" else [lines[i], lines[i]]
        return "".join(lines).encode()
    if op == "truncate":
        return bytes(data[:rng.randrange(len(data) + 1)])
    if op in ("tab", "ctrl", "quote") and lines:
        i = rng.randrange(len(lines))
        j = rng.randrange(len(lines[i]) + 1)
        ins = {"tab": "\t", "ctrl": chr(rng.choice([0, 1, 7, 27, 127])), "quote": '"'}[op]
        lines[i] = lines[i][:j] + ins + lines[i][j:]
        return "".join(lines).encode()
    if op == "bomb":
        return (BOMB + text.replace(": ", ": *b8 #", 1)).encode()
    return bytes(rng.randrange(256) for _ in range(rng.randint(1, 400)))


CSV_CELLS = ["1e308", "-1e308", "nan", "inf", "-inf", "", "x", "1e400", "0x10", "1e9", "-3e9",
             '"', "\x00", "1" * 400, " 1 ", "1e-320"]


def mutate_csv(text: str, rng) -> bytes:
    """One mutation of a CSV record: a hostile cell, a short or long row, a renamed or duplicated
    column, reordered time, or any of :func:`mutate_text`'s raw mutations."""
    rows = [r.split(",") for r in text.splitlines()]
    op = rng.choice(["cell", "cell", "cell", "short", "long", "header", "dup_header", "time",
                     "raw"])
    if op == "raw":
        return mutate_text(text, rng)
    i = rng.randrange(1, len(rows))
    if op == "cell":
        rows[i][rng.randrange(len(rows[i]))] = rng.choice(CSV_CELLS)
    elif op == "short":
        rows[i] = rows[i][:-1]
    elif op == "long":
        rows[i] = rows[i] + ["1"]
    elif op == "header":
        rows[0][rng.randrange(len(rows[0]))] = rng.choice(["", "cmd", "tim", "y y", "x" * 300])
    elif op == "dup_header":
        rows[0][1] = rows[0][2]
    else:
        rows[i][0], rows[i - 1][0] = rows[i - 1][0], rows[i][0]
    return ("\n".join(",".join(r) for r in rows) + "\n").encode()
