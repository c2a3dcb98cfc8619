"""The viewer's animation export: the run so far, drawn as `situated run --animate` draws it."""

from __future__ import annotations

from pathlib import Path

from PIL import Image
from webtools import local_client, session_for

from situated.cli import main
from situated.web import Session, create_app
from situated.web.export import animation_job


def finished(session: Session) -> Session:
    """Run ``session`` until its plan is finished (the default plan takes a few hundred ticks)."""
    session.advance(10_000)
    assert session.status.value == "finished"
    return session


def test_a_finished_run_exports_the_gif_situated_run_writes(tmp_path: Path, capsys):
    """The default plan run to its end in the viewer exports the very GIF `situated run --animate` writes."""
    session = finished(session_for())
    with local_client(create_app(session)) as client:
        reply = client.get("/export/run.gif")
    assert reply.status_code == 200
    assert reply.headers["content-type"] == "image/gif"
    assert reply.headers["content-disposition"] == 'attachment; filename="run.gif"'
    out = tmp_path / "run.gif"
    assert main(["run", "--no-plot", "--animate", str(out)]) == 0
    capsys.readouterr()
    assert reply.content == out.read_bytes()


def test_a_run_in_progress_exports_the_ticks_it_had_when_asked(tmp_path: Path):
    """A run paused part way exports a GIF that loads; ticks run while it is drawn are not in it."""
    session = session_for()
    session.advance(90)
    job = animation_job(session)
    session.advance(100)  # the simulation goes on while the export draws, in a thread
    data = job()
    again = session_for()
    again.advance(90)
    assert animation_job(again)() == data
    path = tmp_path / "part.gif"
    path.write_bytes(data)
    with Image.open(path) as gif:
        assert gif.n_frames > 10


def test_an_export_before_the_first_tick_is_one_line(client):
    """Before any tick there is nothing to animate: a 409 that says so, and the server goes on."""
    reply = client.get("/export/run.gif")
    assert reply.status_code == 409
    assert reply.text == "the run has no ticks to animate yet: play or step it first"
    assert client.get("/export/world.yaml").status_code == 200
