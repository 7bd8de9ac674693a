"""The ``esojax`` console script: ``esojax <command> [key=value ...]``.

Each command is a Hydra app of its own (``conf/<command>.yaml``); this dispatcher
only pops the command name, so overrides, ``--cfg``, ``-m`` multirun and
launchers work as in any Hydra app.
"""

from __future__ import annotations

import functools
import importlib
import os
import re
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

__all__ = ["main"]

if TYPE_CHECKING:
    from omegaconf import DictConfig

CONFIG_PATH = "pkg://esojax.conf"

#: command -> "module:function" taking the composed config.
COMMANDS = {
    "simulate": "esojax.commands.simulate:run",
    "generate": "esojax.commands.generate:run",
    "train": "esojax.commands.train:run",
    "fit": "esojax.commands.fit:run",
    "evaluate": "esojax.commands.evaluate:run",
    "tune": "esojax.commands.tune:run",
    "demo": "esojax.commands.demo:run",
    "experiment": "esojax.commands.experiment:run",
}


#: Two examples per command, shown by ``esojax <command> --help`` (the first also by ``esojax --help``).
EXAMPLES = {
    "simulate": [
        "esojax simulate plant=ns lambdas=[-40,-30,-20] plot=loop.png",
        "esojax simulate plant=my_plant:PLANT params.c1=2.0 sigma_n=0.01",
    ],
    "generate": [
        "esojax generate plant=m1d split=train n=20000 out=data/m1d group=8",
        "esojax generate -m hydra/launcher=slurm split=train out=/shared/m1d shard_range=[0,5],[5,10]",
    ],
    "train": [
        "esojax train plant=m1d data=data/m1d model=lean loss=log_mse epochs=30",
        "esojax train -m hydra/launcher=slurm_train hydra.launcher.nodes=4 plant=ns data=/shared/ns "
        "model=lean init=pretrained lr=3e-4",
    ],
    "fit": [
        "esojax fit plant=my_plant:PLANT out=fits/my_plant minutes=20",
        "esojax fit plant=my_plant:PLANT out=fits/quick minutes=5 init=m1d",
    ],
    "evaluate": [
        "esojax evaluate plant=m1d data=data/m1d",
        "esojax evaluate plant=my_plant:PLANT data=fits/my_plant/data estimator=fits/my_plant/estimator",
    ],
    "tune": [
        "esojax tune experiment=rec.csv weights.IAE=1 weights.IAC=1",
        "esojax tune plant=my_plant:PLANT estimator=fits/my_plant/estimator experiment=rig.csv "
        "weights.IAE=1 constraints.IAC=5",
    ],
    "demo": ["esojax demo", "esojax demo weights.IADEE=1 weights.IAE=0 weights.IAC=0 plot=demo_iadee.png"],
    "experiment": [
        "esojax experiment criteria_vs_bandwidth",
        "esojax experiment tuning_table out_root=results",
    ],
}


#: Keys a command's config stores under another name than the one users type (cli.main maps them).
DISPLAYED_KEYS = {("tune", "recording"): "experiment"}


def _config_text(name: str) -> str:
    from importlib import resources

    return (resources.files("esojax.conf") / f"{name}.yaml").read_text()


def _summary(command: str) -> str:
    """The first comment line of the command's config, without the ``# esojax NAME:`` prefix."""
    first = _config_text(command).splitlines()[0].lstrip("# ")
    return first.split(":", 1)[1].strip() if ":" in first else first


def _group_options(group: str) -> list[str]:
    from importlib import resources

    folder = resources.files("esojax.conf") / group
    names = sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))
    return [n for n in names if n not in ("module", "module_reference")]  # plant=module:ATTRIBUTE's


#: Defaults entries that are structured configs (Hydra's ConfigStore), not files: their options.
SCHEMAS = {"train_config": "esojax.train_config:TrainConfig"}


def _schema_entries(name: str) -> list[tuple[str, str, str]]:
    import dataclasses

    module, _, attribute = SCHEMAS[name].partition(":")
    schema = getattr(importlib.import_module(module), attribute)

    def shown(value) -> str:  # as YAML writes it (0 is not false)
        return {type(None): "null", bool: str(value).lower()}.get(type(value), str(value))

    return [(f.name, shown(f.default), f.metadata.get("help", "")) for f in dataclasses.fields(schema)]


def _defaults_entry(raw: str) -> str | None:
    """``  - plant: m1d  # ...`` -> ``"plant: m1d"``; None for a line outside a defaults list."""
    code = raw.split("#")[0].rstrip()
    return code[4:].strip() if code.startswith("  - ") else None


def _entries(name: str) -> list[tuple[str, str, str]]:
    """``(key, default, meaning)`` of every option a config defines, those of the shared configs
    and schemas in its defaults list after its own (the meaning is the line's comment)."""
    entries, included = [], []
    for raw in _config_text(name).splitlines():
        entry = _defaults_entry(raw)
        if entry is not None:
            if entry in SCHEMAS:
                included += _schema_entries(entry)
            elif ":" not in entry and entry not in ("_self_", "cli_defaults"):
                included += _entries(entry)  # a shared file of options (conf/distributed.yaml)
            continue
        if not raw or raw[0] in " #\t" or raw.startswith(("defaults:", "hydra:")):
            continue
        key, _, rest = raw.partition(":")
        value, _, comment = rest.partition("#")
        entries.append((key, value.strip(), comment.strip()))
    return entries + included


def _groups(command: str) -> list[str]:
    """The config groups a command selects from (``plant``, ``model``, ...)."""
    entries = [_defaults_entry(raw) for raw in _config_text(command).splitlines()]
    return [
        e.split(":")[0].strip()
        for e in entries
        if e and ":" in e and not e.startswith("override") and e != "_self_"
    ]


def _shipped_estimators() -> list[str]:
    """The families an estimator ships for (``esojax/pretrained/<family>/estimator.json``)."""
    from importlib import resources

    folder = resources.files("esojax.pretrained")
    return sorted(p.name for p in folder.iterdir() if (p / "estimator.json").is_file())


#: Words a config's comments may hold that its help shows filled in: what is installed, not a list
#: kept by hand.
FILLED = {"{shipped}": lambda: ", ".join(_shipped_estimators())}


def _filled(comment: str) -> str:
    for word, value in FILLED.items():
        if word in comment:
            comment = comment.replace(word, value())
    return comment


#: The keys a reference case sets (``conf/case/*.yaml``), shown by the help of the commands that
#: take a case.
CASE_KEYS = {
    "params.NAME": "one parameter of the plant family (esojax <command> --cfg job lists them)",
    "sigma_n": "the measurement noise's standard deviation, >= 0",
    "x_test0": "the basic experiment's initial state, one value per plant state",
    "x0": "the final experiment's initial state (the simulated loop's), one value per plant state",
}


def _command_help(command: str) -> str:
    """``esojax <command> --help``: every option of the command's config with its default and
    meaning (the config's own comments), the config groups and their choices, two examples."""
    lines = [f"esojax {command}: {_summary(command)}", "", "options (key=value; default, then what it is):"]
    for key, value, comment in _entries(command):
        key = DISPLAYED_KEYS.get((command, key), key)
        lines.append(f"  {key:<14s} {value:<28s} {_filled(comment)}")
    groups = _groups(command)
    if "case" in groups:  # the case's keys, which a case file sets and the command line overrides
        for key, meaning in CASE_KEYS.items():
            lines.append(f"  {key:<14s} {'(the case)':<28s} {meaning.replace('<command>', command)}")
    if groups:
        lines += ["", "groups (group=choice):"]
        for g in groups:
            lines.append(f"  {g:<14s} {' | '.join(_group_options(g))}")
            if g == "plant":
                lines.append(f"  {'':<14s} or plant=module:ATTRIBUTE, your own family (an esojax.Plant)")
    lines += [
        "",
        "examples:",
        *(f"  {e}" for e in EXAMPLES[command]),
        "",
        "A `???` default must be given. Hydra's own options: esojax " + command + " --hydra-help.",
    ]
    return "\n".join(lines)


def _overview() -> str:
    """``esojax --help``: each command with what it does and an example."""
    lines = [
        "usage: esojax <command> [key=value ...]   (esojax <command> --help for its options)",
        "",
        "commands:",
    ]
    for command in COMMANDS:
        lines += [f"  {command:<11s} {_summary(command)}", f"  {'':<11s}   e.g. {EXAMPLES[command][0]}"]
    lines += ["", "esojax --version: the installed version"]
    return "\n".join(lines)


class UserError(Exception):
    """Bad input from the command line: reported as one line, without a traceback."""


def _report_errors(command: str, run):
    from omegaconf.errors import OmegaConfBaseException

    @functools.wraps(run)
    def wrapped(cfg: DictConfig):
        try:
            return run(cfg)
        except BrokenPipeError:  # `esojax tune ... | head -1`, inside Hydra, which would report it
            _quiet_stdout()
            sys.exit(0)
        except (UserError, ValueError, OSError) as exc:
            print(f"esojax {command}: error: {exc}", file=sys.stderr)
            sys.exit(2)
        except OmegaConfBaseException as exc:  # e.g. a mandatory ``???`` value left unset
            print(f"esojax {command}: error: {str(exc).strip().splitlines()[0]}", file=sys.stderr)
            sys.exit(2)
        except KeyboardInterrupt as exc:  # Ctrl-C: one line, what was kept (esojax.jobs.Interrupted)
            import signal

            signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C while exiting: no traceback
            print(f"esojax {command}: {str(exc) or 'interrupted'}", file=sys.stderr, flush=True)
            sys.stdout.flush()
            # Files are closed and checkpoints finished (esojax.jobs); an interpreter shutdown with
            # XLA's threads mid-work was seen to crash (SIGSEGV), so the process ends here.
            os._exit(130)

    return wrapped


def _usage() -> str:
    return "usage: esojax {" + ",".join(COMMANDS) + "} [key=value ...]  (esojax <command> --help)"


def _persistent_compilation_cache() -> None:
    """Keep XLA executables between runs: a second ``esojax tune`` skips its compiles."""
    from pathlib import Path

    import jax

    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return
    root = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "esojax" / "xla"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # a read-only home: run without the cache
    jax.config.update("jax_compilation_cache_dir", str(root))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)


def main(argv: list[str] | None = None) -> None:
    import signal

    from esojax import jobs

    # Ctrl-C while Hydra and JAX import lands in the command line's code, not in a garbage
    # collector callback that would swallow it (esojax.jobs); each long command sets its own.
    previous = signal.signal(signal.SIGINT, jobs.on_interrupt)
    try:
        try:
            _main(argv)
        finally:
            sys.stdout.flush()  # a closed pipe fails here, caught below, not as Python exits
    except BrokenPipeError:  # `esojax tune --help | head -2`: the reader has what it wanted
        _quiet_stdout()
        sys.exit(0)
    except KeyboardInterrupt:  # before a command ran (a command's own is _report_errors'): nothing written
        print("esojax: interrupted", file=sys.stderr)
        sys.exit(130)
    finally:
        signal.signal(signal.SIGINT, previous)  # main() called in a program of its own: its handler back


def _quiet_stdout() -> None:
    """Point stdout at /dev/null: Python's own flush at exit then has nowhere to fail."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())


def _main(argv: list[str] | None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    # plant=my_arm:ARM names a file in the working directory, as `python -m` would find it: the
    # console script puts the directory on the path itself (the library never changes it).
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.append(os.getcwd())
    if not argv or argv[0] in ("-h", "--help"):
        print(_overview() if argv else _usage(), file=sys.stdout if argv else sys.stderr)
        sys.exit(0 if argv else 2)
    if argv[0] in ("-V", "--version"):
        from importlib import metadata

        print(f"esojax {metadata.version('esojax')}")
        sys.exit(0)
    command, rest = argv[0], argv[1:]
    if command == "experiment" and rest and "=" not in rest[0] and not rest[0].startswith("-"):
        rest = [f"experiment={rest[0]}", *rest[1:]]  # `esojax experiment NAME ...`
    if command == "tune":
        # `esojax tune experiment=FILE` (docs/method.md §5.1): `experiment` is also the config group of
        # `esojax experiment`, so the file travels under the key `recording`.
        rest = [f"recording={a.partition('=')[2]}" if a.startswith("experiment=") else a for a in rest]
    rest = _plant_paths(rest)
    if command not in COMMANDS:
        print(
            f"esojax: error: unknown command {command!r}; commands: {', '.join(COMMANDS)} "
            "(esojax --help says what each does)",
            file=sys.stderr,
        )
        sys.exit(2)
    unnamed = _unnamed_choice(command, rest)
    if unnamed:
        print(f"esojax {command}: error: {unnamed}", file=sys.stderr)
        sys.exit(2)
    rest = _reference_case(command, rest)
    if any(a in ("-h", "--help") for a in rest):
        print(_command_help(command))
        sys.exit(0)
    flag = _bad_flag(command, rest)
    if flag:
        print(f"esojax {command}: error: {flag}", file=sys.stderr)
        sys.exit(2)
    # Hydra and JAX load here, after the help and version answers that need neither; a device
    # per core first, which only counts before JAX starts (esojax.cpu_devices).
    from esojax.cpu_devices import use_every_core

    use_every_core()
    import hydra
    from hydra.errors import HydraException

    from esojax import train_config

    train_config.store()
    _persistent_compilation_cache()
    module_name, _, function = COMMANDS[command].partition(":")
    run = getattr(importlib.import_module(module_name), function)
    app = hydra.main(config_path=CONFIG_PATH, config_name=command, version_base="1.3")(
        _report_errors(command, run)
    )
    # hydra.main reads its overrides from sys.argv; both globals are restored when it returns.
    # Hydra reports its own errors (an unknown config option, a malformed override) over many
    # lines and exits 1; asked to raise instead, they are reported here like any other bad input.
    saved_argv, saved_full_error = sys.argv, os.environ.get("HYDRA_FULL_ERROR")
    sys.argv = [f"esojax {command}", *rest]
    os.environ["HYDRA_FULL_ERROR"] = "1"
    try:
        with warnings.catch_warnings():  # restores the hook on return
            warnings.showwarning = functools.partial(_one_line_warning, command)
            app()
    except HydraException as exc:
        message = _in_our_words(command, exc) or _hydra_message(exc)
        print(f"esojax {command}: error: {message}", file=sys.stderr)
        sys.exit(2)
    except BrokenPipeError:  # the reader of `--cfg job` stopped early: main() says nothing of it
        raise
    except OSError as exc:  # Hydra's own folders (hydra.run.dir, hydra.sweep.dir): the command's are named
        where = f" {exc.filename}" if exc.filename else ""
        print(
            f"esojax {command}: error: cannot make Hydra's run folder{where}: {exc.strerror or exc} "
            "(hydra.run.dir / hydra.sweep.dir)",
            file=sys.stderr,
        )
        sys.exit(2)
    finally:
        sys.argv = saved_argv
        if saved_full_error is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = saved_full_error


def _one_line_warning(command, message, category, filename, lineno, file=None, line=None):
    """A warning as one line in the project's words, without Python's source line."""
    print(f"esojax {command}: warning: {message}", file=sys.stderr)


#: Hydra's own flags (hydra._internal.utils.get_args_parser) -> the values each takes: ``None`` no
#: value, ``()`` any value, else its choices (``--info`` may also stand alone). Spelled out in full:
#: argparse would read ``--experiment`` as an abbreviation of ``--experimental-rerun``.
HYDRA_FLAGS = {
    "--hydra-help": None,
    "--cfg": ("job", "hydra", "all"),
    "-c": ("job", "hydra", "all"),
    "--resolve": None,
    "--package": (),
    "-p": (),
    "--run": None,
    "-r": None,
    "--multirun": None,
    "-m": None,
    "--shell-completion": None,
    "-sc": None,
    "--config-path": (),
    "-cp": (),
    "--config-name": (),
    "-cn": (),
    "--config-dir": (),
    "-cd": (),
    "--experimental-rerun": (),
    "--info": ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath"),
    "-i": ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath"),
}


def _bad_flag(command: str, args: list[str]) -> str | None:
    """A flag Hydra does not know (or a value it does not take), in one line; None if all are fine."""
    position = 0
    while position < len(args):
        arg = args[position]
        position += 1
        if not arg.startswith("-") or arg == "-":
            continue
        name, joined, value = arg.partition("=") if arg.startswith("--") else (arg, "", "")
        if name not in HYDRA_FLAGS:
            key = name.lstrip("-")
            following = args[position] if position < len(args) else ""
            if not joined and following and "=" not in following and not following.startswith("-"):
                value = following  # `--experiment rec.csv`: the value the user meant
            hint = (
                f"; options are key=value: {key}={value or '...'}"
                if key in _options(command) or key.partition(".")[0] in _options(command)
                else ""
            )
            return (
                f"unknown flag {name!r}{hint} (esojax {command} --help lists the options; "
                f"Hydra's flags: {', '.join(f for f in HYDRA_FLAGS if f.startswith('--'))})"
            )
        takes = HYDRA_FLAGS[name]
        if takes is None:
            if joined:
                return f"{name} takes no value, got {arg!r}"
            continue
        if not joined:
            following = args[position] if position < len(args) else None
            if name in ("--info", "-i") and (following is None or following not in takes):
                continue  # --info alone: all
            if following is None:
                return f"{name} needs a value" + (f": one of {', '.join(takes)}" if takes else "")
            value = following
            position += 1
        if takes and value not in takes:
            return f"{name} takes one of {', '.join(takes)}, got {value!r}"
    return None


def _plant_paths(args: list[str]) -> list[str]:
    """``plant=module:attribute`` -> ``plant=module plant.name=module:attribute``.

    ``plant`` is a config group (``plant=m1d`` selects ``conf/plant/m1d.yaml``); a family
    given by its import path selects the group's ``module`` entry and names the path.
    """
    out = []
    by_path = any(a.startswith("plant=") and ":" in a for a in args)
    for arg in args:
        key, sep, value = arg.partition("=")
        if sep and key == "plant" and ":" in value:
            out += ["plant=module", f"plant.name={value}"]
        elif by_path and sep and key.startswith("params."):
            out.append(f"+{arg}")  # the module case's params start empty: each one is added
        else:
            out.append(arg)
    return out


def _unnamed_choice(command: str, args: list[str]) -> str | None:
    """``case=null`` (or any config group given no name): one line naming its choices."""
    for arg in args:
        key, sep, value = arg.partition("=")
        if sep and key in _groups(command) and value.strip() in ("", "null", "~"):
            return f"{key} must name one of: {' | '.join(_group_options(key))} (got {arg!r})"
    return None


def _reference_case(command: str, args: list[str]) -> list[str]:
    """A family with no reference case of its own (``conf/case/<plant>_reference.yaml``; the
    universal families, one registered by a plugin) runs the generic one: its parameters'
    midpoints (``esojax.config.reference_inputs``), as a family given as ``module:attribute`` does."""
    if "case" not in _groups(command) or any(a.partition("=")[0] in ("case", "+case") for a in args):
        return args
    plant = next((a.partition("=")[2] for a in args if a.startswith("plant=")), None)
    if plant is None or plant == "module" or f"{plant}_reference" in _group_options("case"):
        return args
    # A config directory of the user's own (hydra.searchpath=[file://DIR]) may hold the case.
    searched = [
        a.partition("=")[2] for a in args if a.partition("=")[0] in ("hydra.searchpath", "+hydra.searchpath")
    ]
    folders = [Path(d) for value in searched for d in re.findall(r"file://([^,\]\s'\"]+)", value)]
    if any((folder / "case" / f"{plant}_reference.yaml").exists() for folder in folders):
        return args
    return [*args, "case=module_reference"]


def _options(command: str) -> list[str]:
    """The top-level keys of a command's config, as users type them."""
    return [DISPLAYED_KEYS.get((command, key), key) for key, _, _ in _entries(command)]


def _in_our_words(command: str, exc: Exception) -> str | None:
    """An unknown key or config choice, said in the project's words; None for anything else."""
    text = f"{exc}\n{exc.__cause__ or ''}"
    # A typed option (esojax.train_config) given a value of another type: OmegaConf names the type.
    typed = re.search(
        r"Error merging override ([^=\s]+)=.*Value '(.*)' "
        r"(?:of type '\w+' could not be converted to (Integer|Float)|is not a valid bool)",
        text,
        re.S,
    )
    if typed:
        key, value, kind = typed.groups()
        what = {"Integer": "an integer", "Float": "a number", None: "true or false (or 1 or 0)"}[kind]
        return f"{key} must be {what}, got {value!r}"
    unknown_key = re.search(r"Could not override '([^']+)'", text)
    if unknown_key:
        key = unknown_key.group(1)
        head, _, leaf = key.partition(".")
        if head in ("weights", "constraints") and leaf:
            from esojax.criteria import CRITERIA

            return f"{head}: unknown criterion {leaf!r}; known: {', '.join(CRITERIA)}"
        if head == "params" and leaf:
            return (
                f"params: unknown parameter {leaf!r} for this plant family "
                "(esojax simulate --cfg job lists its parameters)"
            )
        return (
            f"unknown option {key!r}; esojax {command} takes: {', '.join(_options(command))} "
            f"(esojax {command} --help says what each is)"
        )
    launcher = re.search(r"In 'hydra/launcher/([^']+)': Could not load 'hydra/launcher/submitit_", text)
    if launcher:
        return (
            f"hydra/launcher={launcher.group(1)} runs the jobs through Hydra's submitit launcher, "
            "which is not installed: pip install hydra-submitit-launcher"
        )
    missing_choice = re.search(r"Could not find '([^'/]+)/([^']+)'", text)
    if missing_choice:
        group, name = missing_choice.groups()
        choices = " | ".join(_group_options(group))
        extra = ", or plant=module:ATTRIBUTE for your own family" if group == "plant" else ""
        return f"unknown {group} {name!r}; choices: {choices}{extra}"
    return None


def _hydra_message(exc: Exception) -> str:
    """One line from a Hydra error: its first paragraph, the cause's first line, the options."""
    from hydra.errors import OverrideParseException

    paragraph = str(exc).strip().split("\n\n")[0]
    message = " ".join(line.strip() for line in paragraph.splitlines() if line.strip())
    if isinstance(exc, OverrideParseException):
        message = f"malformed override {exc.override!r}: {message}"
    if exc.__cause__ is not None and str(exc.__cause__).strip():
        message += f" ({str(exc.__cause__).strip().splitlines()[0]})"
    options = getattr(exc, "options", None)
    if options:
        message += f" (available: {', '.join(sorted(options))})"
    return message
