"""The README's examples run as written, and the commands of docs/ parse.

- Every Python block runs here, each in its own test, found by the section it sits in (not by its index): the ONNX
  one in tests/test_export.py::test_readme_example (beside a model exported by the README's command, without JAX),
  the blocks tagged ``# readme: ...``: SB3's and RLlib's in tests/test_clients.py (``make test-clients``), the JaxMARL
  training loop in tests/test_jaxmarl.py (slow, with jaxmarl: ``make test-all``).
- Every shell command it shows (the lines of its ```sh blocks, and its inline `packhunt ...`, `make ...` and script
  commands) is in :data:`PLAN`, parses with the CLI's parser (a make target: ``make -n`` and the commands of its
  recipe), and names paths that exist (or that a command before it makes). Those that take a minute or less run
  as written in a fresh clone's folder; the plan says why each other one is only parsed.
- Every command of docs/*.md and of checkpoints/*/COMMAND.md (those of packhunt, make and the repository's scripts,
  but the ones written with a placeholder such as ``RUN``) parses the same way and names paths that exist, but run
  folders and results (runs/, results/: what the runs there made); :data:`DOCS_RUNS` are run as written too.
- Every ``packhunt train`` command of them all builds its run's config as the CLI builds it (the trainer stubbed out),
  so a renamed or removed training parameter cannot linger in a command.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path
from unittest import mock

import pytest

from packhunt.frontends.cli import build_parser, main
from packhunt.train import checkpoint, run_folder, runner

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CLIENT_TAGS = {"sb3-recipe", "rllib-recipe"}  # tests/test_clients.py runs these (in .venv-clients) and checks their text
JAXMARL_TAGS = {"jaxmarl-loop"}  # tests/test_jaxmarl.py runs it (slow: a minute of training, cut short; needs jaxmarl)
FENCE = re.compile(r"^```(\w*)\n(.*?)^```\n", re.M | re.S)
HEADING = re.compile(r"^(##+) (.+)$", re.M)
ENDED = ("success", "exposed", "timeout")


def fenced_blocks(text: str | None = None) -> list[tuple[str, str, str]]:
    """``[(section, language, code)]`` of every fenced block; the section is the ``##`` heading above it."""
    text = README.read_text() if text is None else text
    out = []
    for match in FENCE.finditer(text):
        above = [m.group(2) for m in HEADING.finditer(text, 0, match.start()) if m.group(1) == "##"]
        out.append((above[-1] if above else "", match.group(1), match.group(2)))
    return out


def python_blocks() -> dict[str, str]:
    """``{"SECTION #n": code}`` of the Python blocks, n counting the section's Python blocks from 0."""
    out, seen = {}, {}
    for section, lang, code in fenced_blocks():
        if lang == "python":
            n = seen[section] = seen.get(section, -1) + 1
            out[f"{section} #{n}"] = code
    return out


def _ended(outcome) -> bool:
    return outcome in ENDED or outcome in (1, 2, 3)  # a name, or the outcome's integer code


def _check_jax_api(ns):
    assert ns["obs"].shape == (4, 12, 12)


def _check_pettingzoo(ns):
    assert ns["env"].agents == [] and ns["frame"].ndim == 3 and _ended(ns["infos"]["uav_0"]["outcome"])


def _check_trained(ns):
    assert ns["env"].decision_period == 5 and ns["env"].agents == [] and _ended(ns["infos"]["uav_0"]["outcome"])


def _check_vector(ns):
    assert ns["obs"].shape == (1024, 12)


# What each Python block of the README must leave behind (the ONNX and the tagged blocks are tested elsewhere).
BLOCK_CHECKS = {
    "The JAX API #0": _check_jax_api,
    "PettingZoo #0": _check_pettingzoo,
    "PettingZoo #1": _check_trained,
    "The batched Gymnasium env #0": _check_vector,
}


def test_every_python_block_is_tested():
    blocks = python_blocks()
    tagged = {re.match(r"# readme: (\S+)", code).group(1) for code in blocks.values() if code.startswith("# readme: ")}
    onnx = [key for key, code in blocks.items() if "onnxruntime" in code]
    rest = {key for key, code in blocks.items() if not code.startswith("# readme: ") and key not in onnx}
    assert tagged == CLIENT_TAGS | JAXMARL_TAGS and onnx == ["ONNX export #0"] and rest == set(BLOCK_CHECKS)


@pytest.mark.parametrize("key", list(BLOCK_CHECKS))
def test_readme_python_block_runs(key, monkeypatch):
    monkeypatch.chdir(ROOT)  # the paths it names are the checkout's
    namespace: dict = {}
    exec(compile(python_blocks()[key], f"README.md: {key}", "exec"), namespace)
    BLOCK_CHECKS[key](namespace)


# -- shell commands ------------------------------------------------------------------------------------------------
COMMAND = re.compile(r"^(?:nice -n \d+ )?(?:\.venv(?:-clients)?/bin/)?(?:packhunt|make|python) |^[\w./-]+\.py ")
RUN = "run"  # runs as written here, in a fresh clone's folder
SLOW = "run, slow"  # the same, over ~10 s
EXPORT = RUN + " (and tests/test_export.py::test_readme_example runs the ONNX snippet on the model it writes)"

# How each command the README shows is tested: run here, run elsewhere, or only parsed (and why).
PLAN = {
    "make reproduce": "parsed: 14.2 min",
    "make reproduce-quick": "parsed: the whole report at 100 episodes a cell, minutes",
    "packhunt reproduce --quick": "parsed: the whole report at 100 episodes a cell, minutes",
    "make test": "parsed: the test suite itself",
    "make test-all": "parsed: the test suite itself",
    "make demo": SLOW,
    "make robustness": "parsed: 4 policies x 2 scenarios x 2 a_max x 11 sensing rows of 1000 episodes each",
    "make test-clients": "parsed: a test suite (and builds .venv-clients)",
    "nice -n 5 .venv-clients/bin/python examples/sb3_ppo.py --minutes 15 --seed 0": "parsed: trains for 15 min",
    "make bench-vector": "parsed: a throughput benchmark (timed repeats; meaningless beside the tests)",
    "packhunt export --checkpoint checkpoints/bio --out results/policy.onnx": EXPORT,
    "packhunt sweep --config examples/sweep.toml --out runs/sweep": "parsed: trains 8 runs of 100k env-steps",
    "packhunt sweep --config examples/sweep.toml --out runs/sweep --backend ray":
        "parsed: trains 8 runs of 100k env-steps on Ray",
    "packhunt simulate --scenario swarm --groups 3 --policy formation --enemy-accel 0.45 --seed 0 --plot "
    "results/swarm.png --curves results/swarm-curves.png --json": SLOW,
    "packhunt simulate --help": RUN,
    "make test-viewer": "parsed: a test suite (headless Chromium)",
    "make baselines": "parsed: every scripted policy, 20 cells of 1000 episodes each",
}

# The commands of docs/ that run as written here too (the others there train or evaluate for minutes).
DOCS_RUNS = {
    "packhunt eval --checkpoint runs/bio --scenario swarm --groups 3 --enemy-accel 0.45 --episodes 1000 --json":
        SLOW + " (checkpoints/bio-eq40, a run of the fast preset, stands in for the train command's 5.2 min run)",
    "packhunt eval --policy heuristic --scenario group --episodes 1000": SLOW,
    "packhunt train --help": RUN,
}


def readme_commands(text: str | None = None) -> list[str]:
    """Every shell command the README shows, as ``shlex.join`` of its words: each line of its ```sh blocks
    (continuations joined, comments dropped), then each inline code span that starts like a command."""
    text = README.read_text() if text is None else text
    out = []
    for _, lang, code in fenced_blocks(text):
        if lang in ("sh", "bash", "shell"):
            out += [shlex.join(shlex.split(line, comments=True)) for line in code.replace("\\\n", " ").splitlines()
                    if shlex.split(line, comments=True)]
    prose = FENCE.sub("", text)
    for span in re.findall(r"`([^`]+)`", prose):
        words = " ".join(span.split())
        if COMMAND.match(words) and not re.fullmatch(r"(?:\.venv/bin/)?packhunt [\w-]+", words):
            out.append(shlex.join(shlex.split(words)))
    return list(dict.fromkeys(out))


def test_every_command_has_a_plan():
    commands = readme_commands()
    assert sorted(set(commands) - set(PLAN)) == [], "a README command with no plan: add it to PLAN"
    assert sorted(set(PLAN) - set(commands)) == [], "a PLAN entry the README no longer shows"


# -- the commands of docs/ ---------------------------------------------------------------------------------------
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = DOCS + sorted((ROOT / "checkpoints").glob("*/COMMAND.md"))  # the pages whose commands docs_commands checks
# A command written as a pattern rather than as one to type: a placeholder (RUN, RUN_FOLDER, <space>, --seed-index i,
# "..."), or the error line a command prints.
PLACEHOLDER = re.compile(r"\bRUN(?:_FOLDER)?\b|<[^>]*>|\.\.\.|--seed-index [iI]\b|^packhunt \w+: error:")


def docs_commands() -> dict[str, str]:
    """``{command: the page that shows it}`` of every command of :data:`PAGES` that packhunt, make or a repository
    script runs (a fenced line of another tool, such as ``ray start`` or ``cp``, is not ours to check), placeholders
    left out."""
    out = {}
    for page in PAGES:
        for command in readme_commands(page.read_text()):
            if COMMAND.match(command) and not PLACEHOLDER.search(command):
                out.setdefault(command, str(page.relative_to(ROOT)))
    return out


def test_docs_show_commands():
    commands = docs_commands()
    pages = {f"docs/{name}" for name in ("training.md", "checkpoints.md", "performance.md", "cluster.md")}
    assert len(commands) > 30 and pages <= set(commands.values())
    assert sorted(set(DOCS_RUNS) - set(commands)) == [], "a DOCS_RUNS entry docs/ no longer shows"


def _a_docs_output(path: str) -> bool:
    """A path the docs' own runs write (run folders and results are not committed)."""
    return path.split("/")[0] in ("runs", "results")


def _made_by_readme() -> set[str]:
    """The run folders the README's train commands make (a later command may read them)."""
    return {vars(build_parser().parse_args(words[1:]))["out"] for words in map(_packhunt_words, readme_commands())
            if words and words[1:2] == ["train"] and "--help" not in words}


def _packhunt_words(command: str) -> list[str] | None:
    words = shlex.split(command)
    return ["packhunt", *words[1:]] if Path(words[0]).name == "packhunt" else None


def _check_packhunt(argv: list[str], made=None) -> None:
    """``argv`` (after ``packhunt``) parses with the CLI's parser, and the files it reads exist (or ``made(path)``:
    a command before it makes them; by default the README's train commands)."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:  # --help
        assert exit_.code == 0 and "--help" in argv, argv
        return
    reads = [getattr(args, name, None) for name in ("checkpoint", "config", "init")]
    reads += list(getattr(args, "checkpoints", None) or [])  # reproduce --checkpoint RUN ...
    for path in [p for p in reads if isinstance(p, str)]:
        made = made or (lambda path: path in _made_by_readme())
        assert (ROOT / path).exists() or made(path), f"{shlex.join(argv)}: no {path}"
    if argv[0] == "train":
        _check_train_config(argv)


class _Built(Exception):
    """What the stubbed trainer raises: the CLI got as far as the run's config."""


def _check_train_config(argv: list[str]) -> None:
    """``packhunt train ARGV`` builds its config (every ``--param`` a training parameter or an EnvParams field, each
    value allowed) as the CLI builds it; the trainer is stubbed out, so nothing trains. A ``--resume`` reads the
    config of the run that a train command before it in the README or the docs started in its ``--out``."""
    def trainer(config, *args, **kwargs):
        raise _Built(config)

    with mock.patch.object(runner, "train", trainer), contextlib.ExitStack() as stack:
        if "--resume" in argv:
            stored = _started_config(vars(build_parser().parse_args(argv))["out"])
            for module in (checkpoint, run_folder):
                stack.enter_context(mock.patch.object(module, "list_checkpoints", lambda folder: [Path("ckpt")]))
            stack.enter_context(mock.patch.object(checkpoint, "latest_valid", lambda folder, warn=None: "ckpt"))
            stack.enter_context(mock.patch.object(checkpoint, "read_config", lambda path, warn=None: stored))
        with pytest.raises(_Built):
            main(argv)


def _started_config(out: str):
    """The config of the first train command (without --resume) of the README or the docs into ``out``."""
    for command in [*readme_commands(), *docs_commands()]:
        words = _packhunt_words(command)
        if words and words[1:2] == ["train"] and "--resume" not in words and "--help" not in words \
                and vars(build_parser().parse_args(words[1:]))["out"] == out:
            try:
                with mock.patch.object(runner, "train", lambda config, *a, **k: (_ for _ in ()).throw(_Built(config))):
                    main(words[1:])
            except _Built as built:
                return built.args[0]
    raise AssertionError(f"train --resume --out {out}: no train command before it starts that run")


def _check_script(words: list[str]) -> None:
    """A script command: the script exists and defines each option given."""
    script = ROOT / words[0]
    assert script.is_file(), words[0]
    source = script.read_text()
    for option in [w.split("=")[0] for w in words[1:] if w.startswith("--")]:
        assert f'"{option}"' in source, f"{words[0]} has no option {option}"


def _make_recipe(words: list[str]) -> list[list[str]]:
    """The commands ``make -n`` prints for a make command (``make TARGET [VAR=VALUE]``); make fails on an unknown
    target."""
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}  # under make test
    proc = subprocess.run(["make", "-n", "--no-print-directory", *words[1:]], cwd=ROOT, capture_output=True, text=True,
                          env=env)
    assert proc.returncode == 0, proc.stderr
    return [shlex.split(line) for line in proc.stdout.replace("\\\n", " ").splitlines() if line.strip()]


def _check_command(command: str, made=None) -> None:
    words = shlex.split(command)
    if words[:2] == ["nice", "-n"]:
        words = words[3:]
    if Path(words[0]).name == "packhunt":
        _check_packhunt(words[1:], made)
    elif words[0] == "make":
        for line in _make_recipe(words):
            if line and Path(line[0]).name == "packhunt":
                _check_packhunt(line[1:], made)
            elif line[:1] and Path(line[0]).name == "python" and line[1:2] and line[1].endswith(".py"):
                _check_script(line[1:])
    else:
        _check_script(words[1:] if Path(words[0]).name.startswith("python") else words)


def _id(command: str) -> str:
    return command.removeprefix(".venv/bin/")[:60]


@pytest.mark.parametrize("command", list(PLAN), ids=_id)
def test_command_parses_and_its_paths_exist(command, capsys):
    _check_command(command)


@pytest.mark.parametrize("command", list(docs_commands()), ids=lambda c: f"{docs_commands()[c]}: {_id(c)}")
def test_docs_command_parses_and_its_paths_exist(command, capsys):
    _check_command(command, made=_a_docs_output)


@pytest.fixture
def fresh_clone(tmp_path, monkeypatch):
    """A folder laid out as a fresh clone for the files the commands read (no results/, no runs/); the cwd."""
    for name in ("checkpoints", "examples"):
        (tmp_path / name).symlink_to(ROOT / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _run_packhunt(argv: list[str], capsys) -> str:
    try:
        rc = main(argv)
    except SystemExit as exit_:  # --help
        rc = exit_.code
    out, err = capsys.readouterr()
    assert rc == 0, err
    return out


def _runs(plan: str) -> bool:
    return plan.startswith(RUN)


@pytest.mark.parametrize("command", [pytest.param(c, marks=[pytest.mark.slow] if plan.startswith(SLOW) else [])
                                     for c, plan in {**PLAN, **DOCS_RUNS}.items() if _runs(plan)], ids=_id)
def test_command_runs_as_written(command, fresh_clone, capsys):
    words = shlex.split(command)
    if words[0] == "make":  # its recipe's packhunt commands
        lines = [line[1:] for line in _make_recipe(words) if line and Path(line[0]).name == "packhunt"]
    else:
        lines = [words[1:]]
    if "runs/bio" in command:  # what docs/training.md's train command makes: checkpoints/bio-eq40 is that command's run
        (fresh_clone / "runs" / "bio").mkdir(parents=True)
        for name in ("best.ckpt", "metrics.csv"):
            shutil.copy(ROOT / "checkpoints" / "bio-eq40" / name, fresh_clone / "runs" / "bio" / name)
    outputs = [_run_packhunt(argv, capsys) for argv in lines]
    assert lines and all(outputs)
    for argv in lines:  # the files it was asked to write
        args = vars(build_parser().parse_args(argv)) if "--help" not in argv else {}
        written = [args.get(name) for name in ("plot", "curves", "animate", "trajectory", "html")]
        written += [args.get("out")] if argv[0] == "eval" else []
        assert [p for p in written if p and not (fresh_clone / p).exists()] == []
    if "--json" in words:
        assert json.loads(outputs[-1].strip().splitlines()[-1])


def test_inline_paths_exist():
    """The checkout's files and folders the README names in code spans exist (outputs excepted)."""
    prose = FENCE.sub("", README.read_text())
    named = {" ".join(s.split()) for s in re.findall(r"`([^`]+)`", prose)}
    named |= {link.split("#")[0] for link in re.findall(r"\]\(((?:docs|examples|checkpoints|benchmarks|tests)/[^)]+)\)",
                                                          prose)}
    paths = [p for p in named if re.fullmatch(r"(?:checkpoints|docs|examples|benchmarks|tests)/[\w./-]+", p)]
    assert len(paths) > 10
    assert [p for p in sorted(paths) if not (ROOT / p).exists()] == []


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped (the backticks too), spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    return {_slug(m.group(1)) for m in re.finditer(r"^#+ (.+)$", FENCE.sub("", path.read_text()), re.M)}


@pytest.mark.parametrize("page", [README, *PAGES], ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve(page):
    """Every relative link of the README and docs/*.md names a file that exists and, after a '#', one of its
    headings."""
    broken = []
    for link in re.findall(r"\]\(([^)\s]+)\)", FENCE.sub("", page.read_text())):
        if re.match(r"\w+://|mailto:", link):
            continue
        target, _, anchor = link.partition("#")
        path = (page.parent / target).resolve() if target else page
        if not path.exists() or (anchor and path.suffix == ".md" and anchor not in _anchors(path)):
            broken.append(link)
    assert broken == []


def test_one_command_form():
    """The README and docs/ write ``packhunt ...`` (the venv on PATH, which the quick start says how to do), and
    so does every message of the package that prints a command."""
    readme = (ROOT / "README.md").read_text()
    assert ".venv/bin/packhunt" not in readme and "source .venv/bin/activate" in readme
    for page in (ROOT / "docs").glob("*.md"):
        assert ".venv/bin/packhunt" not in page.read_text(), page
    for module in (ROOT / "src" / "packhunt").rglob("*.py"):
        assert ".venv/bin/packhunt" not in module.read_text(), module
