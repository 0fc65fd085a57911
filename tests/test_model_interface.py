"""The typed model interface (jaxelbow.model.Model): both shipped models conform, and a third model
written from the interface alone (a knee: a shank pendulum, 40 lines) is fitted by the shared fit()
without any change to it (docs/models.md, "Add your own model")."""

import math
import dataclasses
import inspect
from dataclasses import dataclass, field
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxelbow.control import delay_init, delay_lag, delay_length, delay_push, delay_read, pid_torque
from jaxelbow.errors import InputError
from jaxelbow.fit import fit, free_structure, make_structure
from jaxelbow.model import MEMBERS, Model, ModelProtocol, PopulationDesign, get_model, missing_members
from jaxelbow.reference import reference_from_trace
from jaxelbow.structure import named_free


# --- a third model, written against the interface only ------------------------------------------------
class KneeParams(NamedTuple):
    k: object  # passive stiffness [N m/rad]
    c: object  # passive damping [N m s/rad]
    kp: object  # proportional gain [N m/rad]
    ki: object  # integral gain [N m/(rad s)]
    delay: object  # reflex latency [s] (named so that nothing can guess it from "latency")


class KneeSubject(NamedTuple):
    inertia: object = 0.35  # shank + foot about the knee [kg m^2]
    lever: object = 0.45  # knee to ankle [m]


@dataclass(frozen=True)
class KneeProtocol:
    force: float = 50.0  # a step force at the ankle from t = 0 [N]
    duration: float = 0.4
    dt: float = 1e-3
    output_dt: float = 2e-3
    max_latency: float = 0.1
    t_start: float = 0.0  # time of output sample 0 [s] (a record may start before the load, as the body's can)

    @property
    def n_outputs(self) -> int:
        return int(round(self.duration / self.output_dt)) + 1


_PRESETS = {"aware": KneeParams(5.0, 1.0, 40.0, 10.0, 0.0), "unaware": KneeParams(5.0, 1.0, 40.0, 10.0, 0.04)}


@dataclass(frozen=True)
class KneeModel:
    name: str = "knee"
    Params: type = KneeParams
    param_names: tuple = KneeParams._fields
    param_units: dict = field(default_factory=lambda: {"k": "N*m/rad", "c": "N*m*s/rad", "kp": "N*m/rad",
                                                       "ki": "N*m/(rad*s)", "delay": "s"})
    fit_params: tuple = KneeParams._fields
    default_free: tuple = ("kp", "delay")
    bounds: dict = field(default_factory=lambda: {"k": (0.0, 50.0), "c": (0.1, 10.0), "kp": (0.0, 200.0),
                                                  "ki": (0.0, 100.0), "delay": (0.0, 0.1)})
    latency_params: tuple = ("delay",)
    time_constant_params: tuple = ()
    conditions: tuple = ("aware", "unaware")
    published_cora: dict = field(default_factory=dict)
    presets_published: bool = False
    channels: tuple = ("ankle_x",)
    channel_units: dict = field(default_factory=lambda: {"ankle_x": "m"})
    condition_labels: dict = field(default_factory=lambda: {"aware": "Aware", "unaware": "Unaware"})
    Subject: type = KneeSubject
    default_subject: KneeSubject = KneeSubject()
    Protocol: type = KneeProtocol
    default_protocol: KneeProtocol = KneeProtocol()
    structures: dict = field(default_factory=lambda: {"gain": named_free("gain", ("kp",)),
                                                      "gain+delay": named_free("gain+delay", ("kp", "delay"))})
    subject_label: str = "reference"
    summaries: tuple = (("ankle_x", "ankle_x", "max", 1e3, "mm"),)
    sweep_reference_kinds: tuple = ("traces",)
    compiles_itself: bool = False
    population: object = None  # no population design: population studies are not asked of the knee here

    def preset(self, condition):
        if condition not in _PRESETS:
            raise InputError(f"unknown knee condition {condition!r}")
        return _PRESETS[condition]

    def validate(self, params, protocol):
        for name in self.param_names:
            if not np.all(np.asarray(getattr(params, name), float) >= 0):
                raise InputError(f"knee parameter {name} must be >= 0")

    def simulate_channels(self, params, subject=KneeSubject(), protocol=KneeProtocol(), *, execution=None):
        """The ankle's forward displacement [m]: I θ'' = F L − k θ − c θ' + PID(−θ(t − δ)), semi-implicit Euler."""
        p = KneeParams(*(jnp.asarray(x) for x in params))
        shape, dtype = jnp.broadcast_shapes(*(x.shape for x in p)), jnp.result_type(*p)
        p = KneeParams(*(jnp.broadcast_to(x, shape).reshape(-1).astype(dtype) for x in p))
        dt, S = protocol.dt, int(round(protocol.output_dt / protocol.dt))
        length = delay_length(protocol.max_latency, dt)
        lag = delay_lag(p.delay, dt, length)
        z = jnp.zeros_like(p.k)

        def step(c, n):
            th, om, integ, line = c
            line, taps = delay_push(line, lag, n, (th, om))
            th_d, om_d = delay_read(taps, lag, "now")
            tau = pid_torque(-th_d, integ, -om_d, p.kp, p.ki, 0.0) - p.k * th - p.c * om
            om = om + dt * (protocol.force * subject.lever + tau) / subject.inertia
            return (th + dt * om, om, integ - dt * th_d, line), subject.lever * th

        def group(c, j):
            c, y = jax.lax.scan(step, c, j * S + jnp.arange(S))
            return c, y[0]

        _, y = jax.lax.scan(group, (z, z, z, delay_init((z, z), length)), jnp.arange(protocol.n_outputs))
        return {"ankle_x": jnp.moveaxis(y, 0, -1).reshape(shape + (protocol.n_outputs,))}

    def output_times(self, protocol):
        return protocol.t_start + jnp.arange(protocol.n_outputs) * protocol.output_dt

    def fit_record(self, subject, protocol):
        return {"subject": dict(subject._asdict()), "protocol": dataclasses.asdict(protocol)}

    def fit_setup(self, record):
        return KneeSubject(**record["subject"]), KneeProtocol(**record["protocol"])

    def validate_subject(self, subject):
        if not float(subject.inertia) > 0:
            raise InputError(f"inertia={subject.inertia!r} must be > 0")

    def subjects_table(self, path=None):
        raise InputError("the knee has no subjects file")

    def protocol_from_table(self, src, table, base_dir=None):
        return KneeProtocol(**(table or {}))


KNEE = KneeModel()


# --- the interface itself ------------------------------------------------------------------------------
def _models():
    return [get_model("elbow"), get_model("body"), KNEE]


@pytest.mark.parametrize("model", _models(), ids=lambda m: m.name)
def test_models_conform_to_the_interface(model):
    assert isinstance(model, Model) and missing_members(model) == []
    for name in MEMBERS:  # the methods take what the interface says they take
        proto = getattr(Model, name, None)
        if callable(proto) and not isinstance(proto, type):
            want = [p for p in inspect.signature(proto).parameters if p != "self"]
            have = inspect.signature(getattr(model, name)).parameters
            assert set(want) <= set(have), (name, want, list(have))
    assert isinstance(model.default_protocol, ModelProtocol)
    assert model is KNEE or isinstance(model.population, PopulationDesign)  # the knee runs no population study
    assert model.param_names == model.Params._fields
    assert set(model.fit_params) <= set(model.param_names) and set(model.fit_params) <= set(model.bounds)
    assert set(model.default_free) <= set(model.fit_params)
    assert set(model.latency_params) | set(model.time_constant_params) <= set(model.param_names)
    assert set(model.param_units) == set(model.param_names)
    assert all(u == "s" for n, u in model.param_units.items() if n in model.latency_params)
    for c in model.conditions:
        p = model.preset(c)
        assert isinstance(p, model.Params)
        for name in model.fit_params:
            lo, hi = model.bounds[name]
            assert lo <= float(getattr(p, name)) <= hi, (model.name, c, name)
        model.validate(p, model.default_protocol)
    model.validate_subject(model.default_subject)
    with pytest.raises(InputError):
        model.preset("no_such_condition")
    assert set(model.channel_units) == set(model.channels) and set(model.condition_labels) == set(model.conditions)
    # a fit.json's record of the subject and protocol (JSON) rebuilds them
    import json

    record = json.loads(json.dumps(model.fit_record(model.default_subject, model.default_protocol)))
    subject, protocol = model.fit_setup(record)
    assert tuple(map(float, subject)) == tuple(map(float, model.default_subject))
    assert protocol == model.default_protocol
    if model is not KNEE:
        bad = dict(record, subject=dict(record["subject"], height_m="tall"))
        with pytest.raises(InputError, match="malformed"):
            model.fit_setup(bad)


def test_an_object_that_lacks_members_is_not_a_model():
    class Half:
        name = "half"

    assert not isinstance(Half(), Model)
    assert "simulate_channels" in missing_members(Half()) and "latency_params" in missing_members(Half())


def test_a_third_model_is_fitted_by_the_shared_fit():
    """Synthetic data of the knee itself (labelled so: generated by the model being fitted) at known
    gains and latencies: the shared fit recovers them, and its checks ask the model what a latency is."""
    protocol = KNEE.default_protocol
    truth = {"aware": KNEE.preset("aware")._replace(kp=60.0), "unaware": KNEE.preset("unaware")._replace(kp=60.0, delay=0.03)}
    t = np.asarray(KNEE.output_times(protocol))
    refs = {c: reference_from_trace(c, t, np.asarray(KNEE.simulate_channels(p, protocol=protocol)["ankle_x"]), protocol,
                                    channel="ankle_x", source="SYNTHETIC knee")
            for c, p in truth.items()}
    structure = free_structure(KNEE)
    assert make_structure(KNEE, "free").free == structure.free
    res = fit(refs, structure, protocol=protocol, starts=4, max_steps=150, patience=20, progress=False)
    assert res.stopped == "converged" and all(res.scores[c]["cora"].total > 0.999 for c in KNEE.conditions)
    for c, p in truth.items():  # measured: kp 59.997 / 59.991, latency 0.02 / 29.98 ms
        assert res.values[f"kp[{c}]"] == pytest.approx(p.kp, rel=0.01), c
        assert res.values[f"delay[{c}]"] == pytest.approx(p.delay, abs=0.001), c
    # the latency check comes from the model's latency_params: "delay[aware]" names no latency
    with pytest.raises(InputError, match="delay.aware.*max_latency"):
        fit(refs, structure, protocol=protocol, bounds={"delay[aware]": (0.0, 0.2)}, starts=1, max_steps=1,
            progress=False)
    with pytest.raises(InputError, match="is not a jaxelbow model.*latency_params"):
        half = type("Half", (), {k: getattr(KNEE, k) for k in ("Params", "conditions", "preset")})()
        fit(refs, dataclasses.replace(structure, model=half), protocol=protocol, starts=1, max_steps=1, progress=False)


def test_laplace_reads_a_record_on_its_own_time_axis():
    """A record whose first sample comes before 0 (t_start < 0, as a pre-tensioned body record does):
    the likelihood interpolates the simulation at the samples' own times, so the intervals of the
    SYNTHETIC knee data cover their generating values (read from 0, the 50 ms shift would land in
    the latency)."""
    from jaxelbow.fit.optimize import FitResult
    from jaxelbow.fit.uncertainty import laplace, samples_from_traces

    protocol = KneeProtocol(t_start=-0.05)
    truth = KNEE.preset("unaware")._replace(kp=60.0, delay=0.03)
    t = np.asarray(KNEE.output_times(protocol))
    y = np.asarray(KNEE.simulate_channels(truth, protocol=protocol)["ankle_x"])
    ts = t[::15]  # 30 frames/s
    ys = np.interp(ts, t, y) + np.random.default_rng(0).normal(0.0, 5e-4, ts.size)
    refs = {"unaware": reference_from_trace("unaware", ts, ys, protocol, channel="ankle_x", source="SYNTHETIC knee")}
    st = free_structure(KNEE, ("unaware",), ("kp", "delay"))
    result = FitResult(st, st.values({"kp[unaware]": 63.0, "delay[unaware]": 0.032}), {}, {}, "mean", 1, 0, 0, 0.0, 0,
                       bounds={q.name: q.bounds for q in st.free_quantities})
    u = laplace(result, samples_from_traces({"unaware": {"ankle_x": (ts, ys)}}, refs), protocol=protocol,
                profile_points=0)
    assert u.map_converged
    lo, hi = u.intervals["delay[unaware]"]  # measured: 29.9-30.1 ms
    assert lo <= 0.03 <= hi, (lo, hi)
    assert u.map_values["kp[unaware]"] == pytest.approx(60.0, rel=0.005)  # measured 60.05


def test_model_selection_of_a_third_model_without_a_held_out_trial():
    """The shared model selection on one noisy SYNTHETIC knee trace per condition (made with a 30 ms
    latency in the unaware condition): the structure that frees the latency wins on BIC, there is no
    held-out split (each row says None), and the table says why."""
    from jaxelbow.fit.selection import compare_references, format_selection
    from jaxelbow.fit.uncertainty import samples_from_traces

    protocol = KNEE.default_protocol
    truth = KNEE.preset("unaware")._replace(kp=60.0, delay=0.03)
    t = np.asarray(KNEE.output_times(protocol))
    y = np.asarray(KNEE.simulate_channels(truth, protocol=protocol)["ankle_x"])
    ts = t[::15]
    ys = np.interp(ts, t, y) + np.random.default_rng(1).normal(0.0, 2e-4, ts.size)
    traces = {"unaware": {"ankle_x": (ts, ys)}}
    refs = {"unaware": reference_from_trace("unaware", ts, ys, protocol, channel="ankle_x", source="SYNTHETIC knee")}
    rows = compare_references(refs, samples_from_traces(traces, refs), KNEE, ("gain", "gain+delay"), protocol=protocol,
                   starts=2, max_steps=80, progress=False)
    by = {r["structure"]: r for r in rows}
    assert by["gain"]["free"] == 1 and by["gain+delay"]["free"] == 2 and by["gain"]["parameters"] == 2
    assert by["gain+delay"]["delta_bic"] == 0 < by["gain"]["delta_bic"]
    assert all(r["heldout"] is None and r["heldout_cora"] is None for r in rows)
    text = format_selection(rows, no_heldout="one trace per condition")
    assert "held-out: none (one trace per condition)" in text and text.splitlines()[1].split()[-1] == "-"
    with pytest.raises(InputError, match="frees kp; it takes no other --free"):
        make_structure(KNEE, "gain", ("unaware",), ("kp", "delay"))


def test_a_mean_sd_corridor_weighs_each_sample_by_its_sd():
    """SYNTHETIC knee 'corridor': the model's response plus noise whose SD grows tenfold along the
    trace, given as the published SD. The likelihood divides each residual by its SD, so the noise
    factor comes out near 1 (a constant-noise likelihood would call it one number in SI), the
    reference rates in corridor mode, and the interval covers the generating gain."""
    from jaxelbow.fit.optimize import FitResult
    from jaxelbow.fit.uncertainty import laplace, samples_from_traces
    from jaxelbow.reference import references_from_traces
    from jaxelbow.testdata import TestTraces

    protocol = KNEE.default_protocol
    truth = KNEE.preset("unaware")._replace(kp=60.0, delay=0.03)
    t = np.asarray(KNEE.output_times(protocol))
    y = np.asarray(KNEE.simulate_channels(truth, protocol=protocol)["ankle_x"])
    ts = t[::8]
    sd = np.linspace(1e-4, 1e-3, ts.size)
    ys = np.interp(ts, t, y) + np.random.default_rng(2).normal(0.0, 1.0, ts.size) * sd
    traces = TestTraces({"unaware": {"ankle_x": (ts, ys)}}, sd={"unaware": {"ankle_x": sd}})
    refs = references_from_traces(traces, conditions=["unaware"], channels=["ankle_x"], protocol=protocol)
    assert refs["unaware"].mode == "corridors"
    samples = samples_from_traces(traces, refs)
    assert set(samples.scale) == {"unaware/ankle_x"}
    st = free_structure(KNEE, ("unaware",), ("kp", "delay"))
    result = FitResult(st, st.values({"kp[unaware]": 63.0, "delay[unaware]": 0.032}), {}, {}, "corridors", 1, 0, 0,
                       0.0, 0, bounds={q.name: q.bounds for q in st.free_quantities})
    u = laplace(result, samples, protocol=protocol, profile_points=0)
    assert u.map_converged and set(u.relative_noise) == {"unaware/ankle_x"}
    assert 0.7 < u.noise_sd["unaware/ankle_x"] < 1.3  # a factor on the published SD
    lo, hi = u.intervals["kp[unaware]"]
    assert lo <= 60.0 <= hi
    assert u.to_dict()["noise_relative_to_published_sd"] == ["unaware/ankle_x"]
    assert u.log_likelihood() == pytest.approx(-sum(0.5 * np.log(2 * np.pi * (u.noise_sd["unaware/ankle_x"] * sd) ** 2))
                                               - ts[ts <= refs["unaware"].time[-1] + 1e-12].size / 2, rel=1e-6)


def test_traces_formed_from_tests_give_their_subjects_to_the_likelihood_and_the_bootstrap():
    """SYNTHETIC knee tests of 3 subjects (gains 55, 60, 65) behind one mean trace (as a folder of
    ISO-MME tests gives): the samples are the tests' own, with their subjects, so a subject bootstrap
    runs and its interval covers the subjects' spread of the gain; without the tests it is refused."""
    from jaxelbow.fit.optimize import FitResult
    from jaxelbow.fit.uncertainty import laplace, samples_from_traces
    from jaxelbow.reference import references_from_traces
    from jaxelbow.testdata import TestTraces

    protocol = KNEE.default_protocol
    t = np.asarray(KNEE.output_times(protocol))
    rng = np.random.default_rng(4)
    runs = []
    for s, kp in ((1, 55.0), (2, 60.0), (3, 65.0)):
        y = np.asarray(KNEE.simulate_channels(KNEE.preset("unaware")._replace(kp=kp, delay=0.03),
                                              protocol=protocol)["ankle_x"])
        runs.append((s, 1, t[::10], np.interp(t[::10], t, y) + rng.normal(0, 2e-4, t[::10].size)))
    mean = np.mean([r[3] for r in runs], axis=0)
    traces = TestTraces({"unaware": {"ankle_x": (t[::10], mean)}}, trials={"unaware": {"ankle_x": runs}})
    assert traces.subjects() == [1, 2, 3] and traces.subjects("aware") == []
    refs = references_from_traces(traces, conditions=["unaware"], channels=["ankle_x"], protocol=protocol)
    samples = samples_from_traces(traces, refs)
    ch, ts, ys, trial, subj = samples.data["unaware/ankle_x"]
    assert sorted(set(subj.tolist())) == [1, 2, 3] and ts.size == 3 * refs["unaware"].time[::10].size
    st = free_structure(KNEE, ("unaware",), ("kp", "delay"))
    result = FitResult(st, st.values({"kp[unaware]": 60.0, "delay[unaware]": 0.03}), {}, {}, "mean", 1, 0, 0, 0.0, 0,
                       bounds={q.name: q.bounds for q in st.free_quantities})
    u = laplace(result, samples, protocol=protocol, profile_points=0, bootstrap=16, seed=1)
    lo, hi = u.bootstrap["intervals"]["kp[unaware]"]
    assert u.bootstrap["subjects"] == 3 and 55.0 < lo < 60.0 < hi < 65.0
    plain = TestTraces({"unaware": {"ankle_x": (t[::10], mean)}})
    with pytest.raises(InputError, match="at least 2 subjects"):
        laplace(result, samples_from_traces(plain, refs), protocol=protocol, profile_points=0, bootstrap=4)


def test_several_subjects_tests_give_a_held_out_split_of_subjects():
    """SYNTHETIC knee tests of 4 subjects (made with a 30 ms latency): ``TestTraces.subset`` forms the
    mean of the chosen subjects' tests again, and the model selection fits subjects 1 and 3 and scores
    on 2 and 4, unseen; one subject per condition has nothing to hold out."""
    from jaxelbow.fit.selection import compare_references, heldout_by_subject
    from jaxelbow.fit.uncertainty import samples_from_traces
    from jaxelbow.reference import references_from_traces
    from jaxelbow.testdata import TestTraces, mean_of_tests

    protocol = KNEE.default_protocol
    t = np.asarray(KNEE.output_times(protocol))[::10]
    rng = np.random.default_rng(7)
    runs = []
    for s, kp in ((1, 55.0), (2, 58.0), (3, 62.0), (4, 65.0)):
        y = np.asarray(KNEE.simulate_channels(KNEE.preset("unaware")._replace(kp=kp, delay=0.03),
                                              protocol=protocol)["ankle_x"])[::10]
        runs.append((s, 1, t, y + rng.normal(0, 2e-4, t.size)))
    tm, mean, sd = mean_of_tests(runs)
    traces = TestTraces({"unaware": {"ankle_x": (tm, mean)}}, {"unaware": {"ankle_x": sd}},
                        {"unaware": {"ankle_x": runs}})
    half = traces.subset([2, 4])
    assert half.subjects() == [2, 4]
    np.testing.assert_allclose(half["unaware"]["ankle_x"][1], (runs[1][3] + runs[3][3]) / 2, rtol=0, atol=1e-15)
    np.testing.assert_allclose(half.sd["unaware"]["ankle_x"], np.std([runs[1][3], runs[3][3]], axis=0, ddof=1))
    assert traces.subset([3]).sd == {}  # one test: no SD
    with pytest.raises(InputError, match=r"no tests of subjects \[9\]"):
        traces.subset([9])
    kw = dict(conditions=["unaware"], channels=["ankle_x"], protocol=protocol)
    held = heldout_by_subject(traces, **kw)
    assert held.what == "fitted to subjects 1, 3, scored on subjects 2, 4" and held.key == "subjects"
    assert heldout_by_subject(traces.subset([1]), **kw) is None
    refs = references_from_traces(traces, **kw)
    rows = compare_references(refs, samples_from_traces(traces, refs), KNEE, ("gain+delay",), protocol=protocol,
                              heldout=held, starts=2, max_steps=60, progress=False)
    (row,) = rows
    assert row["heldout"] == held.what and 0 < row["heldout_cora"] <= 1 and math.isfinite(row["heldout_nlpd"])
    assert "subjects" in row["converged"] and "map_subjects" in row["converged"]


def test_a_population_fit_of_a_third_model():
    """The shared hierarchical inter-subject fit (fit.traces.fit_population_traces) on SYNTHETIC knee
    tests of 6 subjects, each with its own gain (around 60), latency (around 30 ms) and shank inertia:
    it recovers each subject's gain within 5 %, and the subjects' median gain lies inside the
    population median's interval."""
    from jaxelbow.fit.traces import fit_population_traces
    from jaxelbow.testdata import TestTraces

    protocol = KNEE.default_protocol
    t = np.asarray(KNEE.output_times(protocol))
    rng = np.random.default_rng(7)
    subjects, runs, gains = {}, [], {}
    for s in range(1, 7):
        subjects[s] = KneeSubject(inertia=float(0.35 * np.exp(0.15 * rng.normal())))
        gains[s] = float(60.0 * np.exp(0.1 * rng.normal()))
        p = KNEE.preset("unaware")._replace(kp=gains[s], delay=float(0.03 + 0.005 * rng.normal()))
        y = np.asarray(KNEE.simulate_channels(p, subjects[s], protocol)["ankle_x"])
        runs.append((s, 1, t[::6], np.interp(t[::6], t, y) + rng.normal(0, 1e-4, t[::6].size)))
    traces = TestTraces({"unaware": {"ankle_x": (t[::6], np.mean([r[3] for r in runs], axis=0))}},
                        trials={"unaware": {"ankle_x": runs}})
    res = fit_population_traces(KNEE, traces, subjects, conditions=("unaware",), channels=("ankle_x",),
                                free=("kp", "delay"), protocol=protocol, starts=2, max_steps=80)
    h = res.population
    assert h.subjects == list(range(1, 7)) and h.converged, h.warnings
    for s in subjects:
        assert h.subject_values[s]["kp[unaware]"] == pytest.approx(gains[s], rel=0.05), s
    lo, hi = h.mean_interval["kp[unaware]"]
    assert lo <= float(np.median(list(gains.values()))) <= hi
    assert set(h.noise_sd) == {"unaware/ankle_x"}
    with pytest.raises(InputError, match="subject 6 has no anthropometry"):
        fit_population_traces(KNEE, traces, {s: subjects[s] for s in range(1, 6)}, conditions=("unaware",),
                              channels=("ankle_x",), free=("kp", "delay"), protocol=protocol, starts=1, max_steps=2)
