"""The app without a browser: the page's fields checked one by one, the numbers it
shows against ``deadtime simulate``, and the WebSocket protocol per session."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi")

from deadtime.app.loop import FieldError, evaluate, page_loop, starting_gains
from deadtime.cli import main
from deadtime.plant import Plant, get_plant
from deadtime.structures import STRUCTURE_NAMES
from tests.app.client import client as app_client

MSP = {"Kp1": 1.2, "Ki": 0.2, "Kd": 0.8, "Kp2": 0.1, "Kc1": 0.3, "Kc2": 0.05}


def _page(**changes: object) -> dict[str, object]:
    page: dict[str, object] = {"plant": "G2", "structure": "msp-pipd", "gains": dict(MSP),
                               "scenario": {"u_max": "1.6", "disturbance": "0.2"},
                               "w1": "10", "w2": "1"}
    page.update(changes)
    return page


def _simulate_f(capsys: pytest.CaptureFixture[str], *args: str) -> float:
    assert main(["simulate", *args, "--json"]) == 0
    return float(json.loads(capsys.readouterr().out)["F"])


def test_the_page_shows_the_f_that_deadtime_simulate_gives(
        capsys: pytest.CaptureFixture[str]) -> None:
    data = evaluate(page_loop(_page()))
    gains = ",".join(f"{k}={v}" for k, v in MSP.items())
    expected = _simulate_f(capsys, "--plant", "G2", "--structure", "msp-pipd", "--gains", gains,
                           "--u-max", "1.6", "--disturbance", "0.2@50", "--weights", "10,1")
    assert data["F"] == pytest.approx(expected, rel=1e-12)
    iv = data["robustness"]["interval"]
    assert iv is not None and iv[0] < 5.0 < iv[1]
    assert len(data["response"]["t"]) <= 2001 and data["response"]["t"][-1] == 100.0


@pytest.mark.parametrize(("change", "field"), [
    ({"plant": "exp(-5s)/(s+1"}, "plant"),
    ({"plant": "exp(+5s)/(s+1)"}, "plant"),
    ({"model": "1/(s+"}, "model"),
    ({"model_delay": "-1"}, "model_delay"),
    ({"gains": {**MSP, "Ki": "abc"}}, "gain:Ki"),
    ({"gains": {k: v for k, v in MSP.items() if k != "Kd"}}, "gain:Kd"),
    ({"scenario": {"dt": "0.03"}}, "t_final"),
    ({"scenario": {"t_final": "1e6"}}, "t_final"),
    ({"scenario": {"delay_profile": "sine:mean=5,amplitude=9,period=3"}}, "delay_profile"),
    ({"w1": "0", "w2": "0"}, "weights"),
    ({"structure": "nope"}, "structure"),
])
def test_a_bad_field_is_named(change: dict[str, object], field: str) -> None:
    with pytest.raises(FieldError) as caught:
        page_loop(_page(**change))
    assert caught.value.field == field and str(caught.value)


@pytest.mark.parametrize("plant", ["G1", "G2", "G3"])
@pytest.mark.parametrize("key", STRUCTURE_NAMES)
def test_the_page_starts_every_structure_stable(plant: str, key: str) -> None:
    gains = starting_gains(get_plant(plant), key)
    data = evaluate(page_loop(_page(plant=plant, structure=key, gains=gains,
                                               scenario={})))
    assert not data["diverged"] and math.isfinite(data["F"])
    if key != "open-loop":
        assert data["robustness"]["nominal_stable"] is True


def _receive(ws: object, kind: str, limit: int = 400) -> dict[str, object]:
    for _ in range(limit):
        message: dict[str, object] = ws.receive_json()  # type: ignore[attr-defined]
        if message["type"] == kind:
            return message
    raise AssertionError(f"no {kind!r} message")


def test_a_session_evaluates_reports_errors_and_keeps_answering() -> None:
    client = app_client()
    with client.websocket_connect("/ws") as ws:
        hello = _receive(ws, "hello")
        assert "msp-pipd" in hello["structures"] and "hbo" in hello["optimizers"]
        ws.send_json({"type": "evaluate", "seq": 1, "page": _page(plant="exp(-5s)/(s+1")})
        bad = _receive(ws, "invalid")
        assert bad["seq"] == 1 and bad["field"] == "plant" and "position" in bad["message"]
        ws.send_text("not json")
        assert _receive(ws, "invalid")["field"] == "page"
        ws.send_json({"type": "evaluate", "seq": 2, "page": _page()})
        good = _receive(ws, "evaluated")
        assert good["seq"] == 2 and good["F"] == pytest.approx(
            evaluate(page_loop(_page()))["F"], rel=1e-12)
        sid = hello["session"]
        csv = client.get(f"/download/{sid}/response.csv")
        assert csv.status_code == 200 and csv.text.startswith("t,")
        code = client.get(f"/download/{sid}/controller.c")
        assert code.status_code == 200 and "controller_step" in code.text
        missing = client.get(f"/download/{sid}/result.json")
        assert missing.status_code == 400 and "nothing tuned" in missing.text
    assert client.get(f"/download/{sid}/response.csv").status_code == 404  # session gone


def test_a_tuning_reports_progress_and_its_result_json_loads(tmp_path: Path) -> None:
    from deadtime.tuning.record import load_tuned

    client = app_client()
    with client.websocket_connect("/ws") as ws:
        sid = _receive(ws, "hello")["session"]
        ws.send_json({"type": "evaluate", "seq": 1, "page": _page()})
        _receive(ws, "evaluated")
        ws.send_json({"type": "tune", "page": _page(fixed={"Kc2": 0.05}), "optimizer": "pso",
                      "iterations": 4, "pop_size": 8, "seed": 3, "delay_range": "-10%:10%"})
        assert _receive(ws, "tuning")["total"] == 4
        nits = []
        while (message := ws.receive_json())["type"] == "progress":
            nits.append(message["nit"])
            assert message["total"] == 4
        tuned = message
        assert tuned["type"] == "tuned", tuned
        assert nits == sorted(nits) and nits[-1] == 4
        assert set(tuned["gains"]) == set(MSP) and tuned["gains"]["Kc2"] == 0.05  # held
        body = client.get(f"/download/{sid}/result.json")
        assert body.status_code == 200
        (tmp_path / "result.json").write_bytes(body.content)
        loaded = load_tuned(tmp_path / "result.json")
        assert loaded.gains == tuned["gains"] and loaded.delay_range == (4.5, 5.5)
        assert loaded.weights == {"iae": 10.0, "iau": 1.0}
        assert loaded.structure.fixed == {"Kc2": 0.05}
        # F at the nominal delay and at the range's ends; the worst is the tuned F
        rows = json.loads(body.content)["over_delays"]
        assert [r["label"] for r in rows] == ["nominal θ = 5 s", "θ = 4.5 s (-10 %)",
                                              "θ = 5.5 s (+10 %)"]
        assert max(r["F"] for r in rows) <= tuned["F"] * (1 + 1e-12)


def test_a_bad_tuning_request_is_an_error_not_a_crash() -> None:
    client = app_client()
    with client.websocket_connect("/ws") as ws:
        _receive(ws, "hello")
        ws.send_json({"type": "tune", "page": _page(), "optimizer": "hbo", "iterations": 0})
        assert _receive(ws, "tune_error")["field"] == "iterations"
        ws.send_json({"type": "tune", "page": _page(), "delay_range": "-120%:10%"})
        assert _receive(ws, "tune_error")["field"] == "delay_range"
        ws.send_json({"type": "evaluate", "seq": 5, "page": _page()})
        assert _receive(ws, "evaluated")["seq"] == 5


def test_cancelling_a_tuning_stops_it() -> None:
    client = app_client()
    with client.websocket_connect("/ws") as ws:
        _receive(ws, "hello")
        ws.send_json({"type": "tune", "page": _page(), "optimizer": "hbo", "iterations": 500,
                      "pop_size": 30})
        _receive(ws, "progress")
        ws.send_json({"type": "cancel"})
        assert _receive(ws, "cancelled")["type"] == "cancelled"


def test_identify_fills_the_plant_from_a_csv(tmp_path: Path) -> None:
    from tests.identify.records import record

    t, u, y = record("fopdt", "step")
    text = "t,u,y\n" + "\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in
                                 zip(t.tolist(), u.tolist(), y.tolist(), strict=True))
    client = app_client()
    with client.websocket_connect("/ws") as ws:
        _receive(ws, "hello")
        ws.send_json({"type": "identify", "csv": text, "model": "fopdt"})
        done = _receive(ws, "identified")
        assert get_plant(str(done["plant"])).delay == pytest.approx(3.37, rel=1e-6)
        ws.send_json({"type": "identify", "csv": "t,u,y\n1,2\n", "model": "auto"})
        assert _receive(ws, "invalid")["field"] == "csv"
        from tests.identify.test_identify import _mid_transient

        t, u, y = _mid_transient("fopdt")
        text = "t,u,y\n" + "\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in
                                     zip(t.tolist(), u.tolist(), y.tolist(), strict=True))
        ws.send_json({"type": "identify", "csv": text, "model": "fopdt",
                      "initial": "estimate"})
        done = _receive(ws, "identified")
        assert get_plant(str(done["plant"])).delay == pytest.approx(3.37, rel=1e-6)
        ws.send_json({"type": "identify", "csv": text, "model": "fopdt", "initial": "x"})
        assert "initial must be one of" in str(_receive(ws, "invalid")["message"])


@pytest.mark.parametrize(("args", "message"), [
    (["--port", "0"], "--port"),
    (["--port", "70000"], "--port"),
    (["--plant", "exp(-s)/(s+"], "cannot parse plant"),
])
def test_deadtime_app_refuses_bad_options_before_serving(
        args: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["app", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("deadtime: error:") and message in err and err.count("\n") == 0


@pytest.mark.parametrize("change", [
    {"gains": [1, 2]}, {"scenario": "x"}, {"fixed": {"Kp1": "a"}}, {"fixed": [1]},
    {"scenario": {"dt": "-1"}}, {"scenario": {"t_final": "inf"}}, {"filter_n": "-3"},
    {"scenario": {"noise_seed": "inf"}}, {"scenario": {"noise_seed": "1.5"}},
])
def test_malformed_fields_are_named_not_crashes(change: dict[str, object]) -> None:
    with pytest.raises(FieldError):
        page_loop(_page(**change))


def test_malformed_messages_leave_the_session_answering() -> None:
    client = app_client()
    with client.websocket_connect("/ws") as ws:
        _receive(ws, "hello")
        for bad in ([1, 2], "text", {"no": "type"}, {"type": "dance"},
                    {"type": "evaluate", "seq": 1, "page": "abc"},
                    {"type": "start", "page": 5}, {"type": "tune", "page": None},
                    {"type": "identify", "csv": 7}):
            ws.send_text(json.dumps(bad))
            reply = ws.receive_json()
            assert reply["type"] in ("invalid", "tune_error", "start"), (bad, reply)
            assert "internal error" not in str(reply.get("message", "")), (bad, reply)
        ws.send_json({"type": "evaluate", "seq": 9, "page": _page()})
        assert _receive(ws, "evaluated")["seq"] == 9


def test_deadtime_app_without_its_extras_says_how_to_get_them(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(__import__("sys").modules, "uvicorn", None)
    assert main(["app"]) == 2
    err = capsys.readouterr().err
    assert 'pip install -e ".[app]"' in err and "uvicorn" in err


def test_the_page_shows_the_loop_at_the_ends_of_its_delay_range() -> None:
    from dataclasses import replace

    from deadtime.cost import BatchCost, Objective
    from deadtime.delay.profiles import ConstantDelay
    from deadtime.structures import make_structure

    loop = page_loop(_page(delay_range="-20%:+30%"))
    data = evaluate(loop)
    ends = data["range_ends"]
    assert [e["theta"] for e in ends] == [4.0, 6.5]
    assert [e["label"] for e in ends] == ["θ = 4 s (-20 %)", "θ = 6.5 s (+30 %)"]
    # each end's F is the loop's F at that constant true delay, computed on its own
    structure = make_structure("msp-pipd")
    free = structure.free_from_mapping(MSP)
    for end in ends:
        cost = BatchCost(get_plant("G2"), structure,
                         replace(loop.scenario, plant_delay=ConstantDelay(end["theta"])),
                         Objective.paper(10, 1))
        assert end["F"] == pytest.approx(cost(free)[0], rel=1e-12) and not end["diverged"]
        assert len(end["y"]) == len(data["response"]["t"]) == len(end["u"])
    assert ends[0]["y"] != data["response"]["y"] != ends[1]["y"]
    assert evaluate(page_loop(_page()))["range_ends"] == []  # no range, no ends


@pytest.mark.parametrize(("text", "fragment"), [
    ("20", "expected LOW:HIGH"),
    ("-120%:+20%", "delay <= 0"),
    ("3:1", "inverted"),
])
def test_a_bad_delay_range_is_named(text: str, fragment: str) -> None:
    with pytest.raises(FieldError) as caught:
        page_loop(_page(delay_range=text))
    assert caught.value.field == "delay_range" and fragment in str(caught.value)


def test_a_design_request_is_checked_and_a_rejected_fit_says_why() -> None:
    from tests.identify.records import exact_output

    true = Plant((1.5,), (6.0, 5.5, 1.0), 3.43)
    t = np.arange(1500) * 0.1
    u = (t >= 2.0).astype(float)
    y = exact_output(true, t, u)  # noise-free second order: an FOPDT leaves structure
    text = "t,u,y\n" + "\n".join(f"{a!r},{b!r},{c!r}" for a, b, c in
                                 zip(t.tolist(), u.tolist(), y.tolist(), strict=True))
    client = app_client()
    with client.websocket_connect("/ws") as ws:
        _receive(ws, "hello")
        ws.send_json({"type": "design", "csv": text, "model": "fopdt", "ms": "0.9"})
        bad = _receive(ws, "tune_error")
        assert bad["field"] == "design_ms" and "> 1" in bad["message"]
        ws.send_json({"type": "design", "csv": "", "model": "fopdt"})
        assert _receive(ws, "tune_error")["field"] == "csv"
        ws.send_json({"type": "design", "csv": text, "model": "fopdt", "ms": 1.6})
        assert _receive(ws, "designing")["type"] == "designing"
        refused = _receive(ws, "tune_error")
        assert refused["field"] == "csv"
        assert "no design from this fopdt model" in refused["message"]
        assert "residuals are not white" in refused["message"]
