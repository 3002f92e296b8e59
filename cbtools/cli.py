"""The `cbtools` command: the Typer app, the generic commands, and the one error boundary.

Every domain adds its stage commands through `cbtools/<domain>/commands.py:register(app)`.
Heavy libraries are imported inside the commands, so `cbtools --help` stays instant.
"""

from __future__ import annotations

import errno
import importlib
import json
import os
import sys
from pathlib import Path

import typer

from cbtools.cli_stage import PANELS, CbGroup
from cbtools.errors import BadInput, CbtoolsError

app = typer.Typer(
    name="cbtools",
    cls=CbGroup,  # one way of showing help for every command (see cli_stage.polish)
    rich_markup_mode="rich",  # help is Rich markup: cli_stage.polish escapes it, so [x] shows
    help="Construction-robotics toolkit: every stage reads and writes MCAP logs.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

DOMAINS = ("lfd", "twin", "pose", "ctrl")


@app.command()
def info(log: Path = typer.Argument(..., help="An MCAP log."),
         as_json: bool = typer.Option(False, "--json", help="Print one JSON object.")):
    """Channels, types, counts, time span, attachments and the provenance record of LOG."""
    from cbtools.log.info import describe, render

    summary = describe(log)
    if as_json:
        typer.echo(json.dumps(summary, indent=2, sort_keys=True))
    else:
        render(summary)


@app.command()
def export(log: Path = typer.Argument(..., help="An MCAP log."),
           topic: str = typer.Option(..., "--topic", "-t", help="The topic to export."),
           fmt: str = typer.Option("parquet", "--format", "-f", help="parquet or csv."),
           output: Path = typer.Option(..., "-o", "--output", help="The table file to write."),
           force: bool = typer.Option(False, "--force/--no-force", show_default=False,
                                      help="Overwrite an existing output.")):
    """One topic as a table (one row per message, nested fields flattened)."""
    from cbtools.log.export import export_topic

    rows = export_topic(log, topic, fmt, output, force=force)
    typer.echo(f"wrote {rows} rows of {topic} to {output}", err=True)


@app.command()
def view(logs: list[Path] = typer.Argument(..., help="One or more MCAP logs."),
         save: Path | None = typer.Option(None, "--save", help="Write an .rrd file "
                                             "instead of opening a viewer (works headless)."),
         force: bool = typer.Option(False, "--force/--no-force", show_default=False,
                                    help="Overwrite an existing --save file."),
         web: bool = typer.Option(False, "--web", help="Serve Rerun's web viewer on 127.0.0.1 and "
                                  "print its URL instead of opening a window (what happens anyway "
                                  "without a display); Ctrl-C stops it."),
         web_port: int = typer.Option(0, "--web-port", min=0, max=65535, help="Port of the web "
                                      "viewer; 0: 9090 when free, else any free port."),
         serve_seconds: float | None = typer.Option(None, "--serve-seconds", min=0, hidden=True,
                                                    envvar="CBTOOLS_VIEW_SERVE_S",
                                                    help="Stop serving after this many seconds (tests).")):
    """Show logs in Rerun: standard types via Rerun's MCAP loader, cbtools types by cbtools.

    Opens the Rerun viewer; --web (or no display) serves the web viewer on 127.0.0.1 instead.
    """
    from cbtools.stage import check_output
    from cbtools.view.render import view_logs

    if save is not None:
        if web:
            raise BadInput("--web and --save: choose one (--save writes a file, --web serves a viewer)")
        check_output(save, logs, force)
    out = view_logs(logs, save, web=web, web_port=web_port or None, serve_s=serve_seconds)
    if out is not None:
        typer.echo(f"wrote {out}", err=True)


@app.command("run")
def run_pipeline(pipeline: Path = typer.Argument(..., help="A pipelines/*.toml file."),
                 out: Path = typer.Option(..., "--out", help="Directory for the stage outputs."),
                 force: bool = typer.Option(False, "--force/--no-force", show_default=False,
                                            help="Rerun every stage, "
                                            "ignoring the cache, and overwrite files in "
                                            "--out that this runner did not write."),
                 set_: list[str] = typer.Option([], "--set", help="Override a parameter: "
                                                "STAGE.KEY=VALUE (TOML value)."),
                 quiet: bool = typer.Option(False, "--quiet/--no-quiet", "-q", show_default=False,
                                            help="No progress output."),
                 executor: str = typer.Option("local", "--executor", help="local: the stages in "
                                              "order on this machine; ray: each stage when its inputs "
                                              "exist, independent ones at once, shards on the cluster."),
                 ray_address: str = typer.Option("", "--ray-address", help="Ray cluster for --executor "
                                                 "ray; empty: $CBTOOLS_RAY_ADDRESS, else a local Ray.")):
    """Run a pipeline's stages in order, skipping those whose inputs and params are unchanged.

    Each stage writes <out>/<name>.mcap; a file there that the runner did not write itself
    is kept unless --force.
    """
    from cbtools.pipeline.runner import print_summary, run_file

    results = run_file(pipeline, out, force=force, overrides=set_, quiet=quiet, executor=executor,
                       ray_address=ray_address)
    print_summary(results)


@app.command("filter")
def filter_cmd(log: Path = typer.Argument(..., help="An MCAP log."),
               output: Path = typer.Option(..., "-o", "--output", help="The log to write."),
               include: list[str] = typer.Option([], "--include", "-i",
                                                 help="Topic regex to keep (anchored)."),
               exclude: list[str] = typer.Option([], "--exclude", "-x",
                                                 help="Topic regex to drop (anchored)."),
               start: str | None = typer.Option(None, "--start", help="ns or RFC 3339."),
               end: str | None = typer.Option(None, "--end", help="ns or RFC 3339."),
               force: bool = typer.Option(False, "--force/--no-force", show_default=False,
                                          help="Overwrite the output.")):
    """Copy a log keeping some topics and a time range (messages copied byte for byte)."""
    from cbtools.cli_util import invoke, parse_time_ns

    invoke("filter", [log], output, {"include": include, "exclude": exclude,
                                     "start_ns": parse_time_ns(start, "--start"),
                                     "end_ns": parse_time_ns(end, "--end")}, force=force)


@app.command()
def merge(logs: list[Path] = typer.Argument(..., help="Two or more MCAP logs."),
          output: Path = typer.Option(..., "-o", "--output", help="The log to write."),
          force: bool = typer.Option(False, "--force/--no-force", show_default=False,
                                     help="Overwrite the output.")):
    """Merge logs into one (a topic present in several must carry one type)."""
    from cbtools.cli_util import invoke

    invoke("merge", logs, output, {}, force=force)


@app.command()
def stages():
    """List every registered stage and its parameters."""
    import dataclasses

    from cbtools.stage import all_stages

    for name, spec in sorted(all_stages().items()):
        fields = ", ".join(f.name for f in dataclasses.fields(spec.config))
        typer.echo(f"{name:20s} {fields}")


def _register_domains() -> None:
    for domain in DOMAINS:
        name = f"cbtools.{domain}.commands"
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name in (name, f"cbtools.{domain}"):
                continue
            raise
        module.register(app)


_register_domains()

GENERIC_PANELS = {"info": "Logs", "export": "Logs", "view": "Logs", "filter": "Logs",
                  "merge": "Logs", "run": "Pipelines", "stages": "Pipelines"}
"""`cbtools --help` panels of the generic commands (stage commands: cli_stage.PANELS)."""
PANEL_ORDER = ("Logs", "Pipelines", *PANELS.values())


def _set_panels() -> None:
    """Each command in its study's panel, the panels in PANEL_ORDER."""
    def panel(info) -> str | None:
        return info.rich_help_panel if isinstance(info.rich_help_panel, str) else None

    for info in app.registered_commands:
        name = info.name or info.callback.__name__.replace("_", "-")
        if panel(info) is None:
            info.rich_help_panel = GENERIC_PANELS.get(name)
    for group in app.registered_groups:  # a domain's group: the panel of its commands
        if panel(group) is None:
            panels = {panel(c) for c in group.typer_instance.registered_commands}
            group.rich_help_panel = panels.pop() if len(panels) == 1 else None

    def rank(info) -> int:
        p = panel(info)
        return PANEL_ORDER.index(p) if p in PANEL_ORDER else len(PANEL_ORDER)

    app.registered_commands.sort(key=rank)  # stable: within a panel, the order of registration


_set_panels()


def main(argv: list[str] | None = None) -> None:
    """Entry point: CbtoolsError -> one line on stderr and its exit code; bugs keep traces.

    Typer's standalone mode handles usage errors (exit 2) and --help itself.
    """
    try:
        app(args=argv, prog_name="cbtools")
    except CbtoolsError as exc:
        typer.echo(f"cbtools: error: {printable(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        sys.exit(130)
    except OSError as exc:
        # The machine, not the code: a full disk or quota, a read-only file system. Whatever
        # was being written was a temporary file of its own, removed on the way out.
        if exc.errno not in _ENVIRONMENT_ERRNOS:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        typer.echo(f"cbtools: error: {where}{os.strerror(exc.errno).lower()}; "
                   "nothing was written", err=True)
        sys.exit(2)


def printable(text: str) -> str:
    """One line a terminal shows as it is: control characters (a newline or an escape
    sequence in a name read from a log) written as escapes, never interpreted."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


_ENVIRONMENT_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG}


__all__ = ["BadInput", "app", "main"]
