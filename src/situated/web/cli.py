"""``situated serve``: watch and edit the delivery robot's world in the browser."""

from __future__ import annotations

import contextlib
import ipaddress
import math
import re
import socket
from pathlib import Path
from typing import TYPE_CHECKING

import click
from click.core import ParameterSource

from situated.delivery.bundle import Bundle, is_bundle, open_bundle
from situated.delivery.recording import bundle_world_source, world_source
from situated.delivery.scenario import load_scenario
from situated.errors import SituatedError

if TYPE_CHECKING:
    from situated.web.session import Session

__all__ = ["serve"]


def _plan(text: str | None) -> tuple[str, ...] | None:
    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise SituatedError("--plan: expected comma-separated location names, e.g. o109,storage")
    return names


def _finite(_ctx: click.Context, _param: click.Parameter, value: float) -> float:
    # FloatRange lets NaN through: every comparison with it is false.
    if not math.isfinite(value):
        raise click.BadParameter(f"expected a finite number of ticks per second, got {value}")
    return value


# What a Host header's name may be, less the port: a DNS name, an IPv4 address, or an IPv6 one.
_HOST_NAME = re.compile(r"(\*\.)?[a-z0-9]([a-z0-9.-]*[a-z0-9])?|[0-9a-f:.]+", re.IGNORECASE)


def _host_names(_ctx: click.Context, _param: click.Parameter, values: tuple[str, ...]) -> tuple[str, ...]:
    for value in values:
        if not _HOST_NAME.fullmatch(value):
            raise click.BadParameter(
                f"expected a host name or address (or *.domain for its subdomains), got {value!r}"
            )
    return values


def _is_loopback(host: str) -> bool:
    with contextlib.suppress(ValueError):
        return ipaddress.ip_address(host).is_loopback
    return host == "localhost"


def _listen(host: str, port: int) -> socket.socket:
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as err:
        raise SituatedError(f"--host: cannot resolve {host!r}: {err.strerror}") from None
    family, kind, proto, _, address = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
        sock.listen(128)  # before the address is printed: a browser opened at once is queued, not refused
    except OSError as err:
        sock.close()
        raise SituatedError(f"cannot listen on {host}:{port}: {err.strerror}") from None
    sock.set_inheritable(True)
    return sock


@click.command()
@click.argument("world", default="default", metavar="[WORLD]")
@click.option("--plan", help="Comma-separated location names; the world's own plan by default.")
@click.option(
    "--host",
    default="127.0.0.1",
    show_default=True,
    help="Address to listen on. Anyone who can reach it can edit the simulation.",
)
@click.option(
    "--allow-host",
    "allow_hosts",
    multiple=True,
    callback=_host_names,
    metavar="NAME",
    help=(
        "Another host name the page may be opened under (repeatable). Only 127.0.0.1, localhost"
        " and --host's value are answered otherwise: any other Host header gets 403."
    ),
)
@click.option(
    "--port", type=click.IntRange(0, 65535), default=8765, show_default=True, help="0 picks a free port."
)
@click.option(
    "--speed",
    type=click.FloatRange(min=0, min_open=True, max=1e6),
    callback=_finite,
    default=30.0,
    show_default=True,
    help="Ticks per second to start at.",
)
@click.option("--play", is_flag=True, help="Start running at once instead of paused.")
@click.option(
    "--history",
    type=click.IntRange(min=1000),
    default=200_000,
    show_default=True,
    help="Ticks of traces kept for the timelines and exports.",
)
@click.option(
    "--controller",
    type=click.Choice(["python", "rules"]),
    default="python",
    show_default=True,
    help="Run the middle and top layers in Python, or from the seed's rules (the plan is then read-only).",
)
@click.option(
    "--middle-rules",
    multiple=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Rule files for the middle layer, in the page's editor (repeatable); implies --controller rules.",
)
@click.option(
    "--top-rules",
    multiple=True,
    type=click.Path(dir_okay=False, path_type=Path),
    help="Rule files for the top layer, in the page's editor (repeatable); implies --controller rules.",
)
@click.option(
    "--replay",
    "replay_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Show the run recorded in this trace (of 'situated run --trace' or a sweep's record) instead.",
)
def serve(  # noqa: PLR0913, PLR0917 - one parameter per option
    world: str,
    plan: str | None,
    host: str,
    allow_hosts: tuple[str, ...],
    port: int,
    speed: float,
    play: bool,
    history: int,
    controller: str,
    middle_rules: tuple[Path, ...] = (),
    top_rules: tuple[Path, ...] = (),
    replay_path: Path | None = None,
) -> None:
    """Serve a live viewer and editor for the delivery robot in WORLD (a YAML file, default, trap).

    WORLD may also be a scenario folder or .zip that the page's "Export scenario" wrote.

    Open the printed address in a browser; stop with Ctrl-C.
    """
    try:
        import uvicorn

        from situated.web.server import UVICORN_SETTINGS, create_app
    except ModuleNotFoundError as err:
        raise click.ClickException(
            f"'situated serve' needs {err.name}: pip install 'situated[web]'"
        ) from None

    if replay_path is not None:
        session: Session = _replay_session(replay_path, speed)
    else:
        session = _live_session(world, plan, controller, middle_rules, top_rules, speed, history)
    if play:
        session.play()
    sock = _listen(host, port)
    bound = sock.getsockname()[1]
    shown = f"[{host}]" if ":" in host else host
    source = session.scenario.source
    what = source if replay_path is None else f"a replay of {replay_path} ({source})"
    click.echo(f"situated: serving {what} at http://{shown}:{bound}/ (Ctrl-C to stop)")
    if not _is_loopback(host):
        click.echo(f"situated: warning: anyone who can reach {host} can watch and edit this simulation")
    config = uvicorn.Config(
        create_app(session, hosts=(host, *allow_hosts)),
        log_level="warning",
        timeout_graceful_shutdown=2,
        lifespan="on",
        **UVICORN_SETTINGS,
    )
    server = uvicorn.Server(config)
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass  # uvicorn has shut down cleanly and passes the Ctrl-C on
    finally:
        sock.close()
    click.echo("situated: stopped")


def _replay_session(replay_path: Path, speed: float) -> Session:
    """The session of ``serve --replay``; the recording names everything else, so nothing else is given."""
    from situated.web.replay import ReplaySession

    ctx = click.get_current_context()
    given = [
        p
        for p in ("world", "plan", "controller", "middle_rules", "top_rules")
        if ctx.get_parameter_source(p) is not ParameterSource.DEFAULT
    ]
    if given:
        raise SituatedError(
            "--replay: the trace's recording names the world, plan, controller and programs;"
            f" drop the {given[0].replace('_', '-')}"
        )
    return ReplaySession(replay_path, speed=speed)


def _live_session(  # noqa: PLR0913, PLR0917 - serve's options
    world: str,
    plan: str | None,
    controller: str,
    middle_rules: tuple[Path, ...],
    top_rules: tuple[Path, ...],
    speed: float,
    history: int,
) -> Session:
    """The session of ``serve WORLD``: a world file, or a scenario folder or zip "Export scenario" wrote."""
    from situated.web.axioms import live_rules_for
    from situated.web.scenario_export import plan_change_edits
    from situated.web.session import ControllerKind, Session

    bundle = open_bundle(world) if is_bundle(world) else Bundle(load_scenario(world))
    scenario = bundle.scenario
    live = live_rules_for(bundle, middle_rules, top_rules)
    if live is not None:
        controller = "rules"
    names = _plan(plan)
    if names is not None:
        for name in names:
            if name not in scenario.world.locations:
                known = ", ".join(sorted(scenario.world.locations)) or "none"
                raise SituatedError(f"--plan: unknown location {name!r} (the world has: {known})")
    kind = ControllerKind(controller)
    # The world file's text, for the recording the page can export (situated.web.replay).
    source = bundle_world_source(bundle, world) if is_bundle(world) else world_source(world)
    session = Session(
        scenario, names, controller=kind, speed=speed, history=history, rules=live, world_source=source
    )
    session.rewind.schedule(plan_change_edits(bundle.plan_changes))
    return session
