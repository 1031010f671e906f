#!/usr/bin/env python3
"""Per-sample cost of the extended model beside NPAM's (prints figures; asserts nothing).

For the thesis case(s) given, with the induced velocity of an NPAM Option 2
update: µs per sample of

* the scalar fast path — NPAM ``WingState.force_scalar(ḣ, θ)`` against
  ``ExtendedState.force_scalar(ḣ, ḧ, θ, θ̇, θ̈)`` (every term on, causal
  Jones-Wagner filter), the estimator's per-sample path;
* the vectorised period evaluation over ``--samples`` samples — NPAM
  ``WingState.force`` against ``ExtendedModel.forces`` (periodic
  Theodorsen lag by FFT, cell-averaged sign switch), µs per sample.

Then the estimator path: the model call and the whole core per paired sample for
``model`` npam, extended and vortex with ``vortex_path`` table (extended + the
vortex table at the plunge phase; the marched path is ``bench_wrench_cost.py``'s),
and the time of one vortex table (computed in the background; the model's
compiled loop is loaded first, and that time printed apart).

Target: extended ≤ 2× NPAM per sample.

    python benchmarks/bench_extended.py [--repeat 20] [--cases 0002 1003 2000]
"""

import argparse
from dataclasses import replace
import math
import statistics
import time

from npam_ros.models.cases import thesis_case
from npam_ros.models.npam import option2
from npam_ros.models.unsteady import ExtendedConstants, ExtendedModel, Motion, Terms


def best_us(fn, repeat: int, number: int = 1) -> float:
    """Best-of-``repeat`` wall time of ``number`` calls, in µs per call."""
    return best_pair_us(fn, fn, repeat, number)[0]


def best_pair_us(fa, fb, repeat: int, number: int = 1):
    """Best-of-``repeat`` µs per call of ``fa`` and ``fb``, timed alternately.

    Interleaving puts both under the same load (the machine is shared with
    OpenFOAM), so their ratio is steadier than two separate best-ofs.
    """
    ta, tb = [], []
    for _ in range(repeat):
        for fn, out in ((fa, ta), (fb, tb)):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            out.append((time.perf_counter() - t0) / number)
    return min(ta) * 1e6, min(tb) * 1e6


TERMS = {
    'E* (recommended)': Terms(added_mass=True, rotational=True, wagner='jones', sine_lift=True),
    'all, chord, Jones': Terms(formulation='chord', added_mass=True, rotational=True,
                               wagner='jones', sine_lift=True, lev=True),
    'all, wind, Jones': Terms(added_mass=True, rotational=True, wagner='jones',
                              sine_lift=True, lev=True),
    'added mass only': Terms(added_mass=True),
}


def main() -> None:
    """Run the benchmark and print a table."""
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--repeat', type=int, default=20)
    p.add_argument('--samples', type=int, default=2000)
    p.add_argument('--cases', nargs='*', default=['0002', '1003', '2000'])
    a = p.parse_args()
    n = a.samples
    print(f'{"case":6} {"extended terms":20} {"NPAM 1 us":>9} {"ext 1 us":>9} {"ratio":>6} '
          f'{"NPAM vec us/s":>13} {"ext vec us/s":>12} {"ratio":>6}')
    ratios_s, ratios_v = [], []
    for name in a.cases:
        case = thesis_case(name)
        kin = case.kinematics
        r2 = option2(kin, case.coefficients, 'constant', n=n)
        st = r2.state
        t = kin.period_samples(n)
        hd, th = kin.plunge_rate(t), kin.pitch(t)
        m = Motion.from_kinematics(kin, t)
        one = (float(m.hdot[7]), float(m.hddot[7]), float(m.theta[7]), float(m.thetadot[7]),
               float(m.thetaddot[7]))
        for label, terms in TERMS.items():
            model = ExtendedModel(ExtendedConstants(), terms, 0.25)
            es = model.state(st.induced, kin.period / n)
            npam_s, ext_s = best_pair_us(lambda: st.force_scalar(one[0], one[2]),
                                         lambda: es.force_scalar(*one), a.repeat, 5000)
            vec_terms = replace(terms, wagner='theodorsen' if terms.wagner != 'none' else 'none')
            vm = ExtendedModel(ExtendedConstants(), vec_terms, 0.25)
            npam_v, ext_v = best_pair_us(lambda: st.force(hd, th),
                                         lambda: vm.forces(kin, st.induced, n,
                                                           contributions=False),
                                         a.repeat, 5)
            npam_v, ext_v = npam_v / n, ext_v / n
            ratios_s.append(ext_s / npam_s)
            ratios_v.append(ext_v / npam_v)
            print(f'{name:6} {label:20} {npam_s:9.2f} {ext_s:9.2f} {ext_s / npam_s:6.2f} '
                  f'{npam_v:13.3f} {ext_v:12.3f} {ext_v / npam_v:6.2f}')
    print(f'\nmedian ratio extended/NPAM: scalar {statistics.median(ratios_s):.2f}, '
          f'vectorised {statistics.median(ratios_v):.2f} (target <= 2)')
    print('note: the vectorised extended time includes evaluating the kinematics '
          '(ḣ, ḧ, θ, θ̇, θ̈) and the FFT lag; NPAM\'s is given ḣ and θ.')
    estimator_path()


def estimator_path() -> None:
    """The estimator's own per-sample cost: model npam vs extended, model call and whole core.

    The model call is ``NpamSampler.wrench_sample`` against
    ``ExtendedSampler.wrench_sample`` (force and moment; it also derives ḧ, θ̈ from the
    identified harmonic kinematics); the whole core is ``add_plunge`` +
    ``add_pitch`` of :class:`npam_ros.estimator.core.EstimatorCore` (pairing,
    stream checks, force, stroke tracking) over 1 s of 1 kHz samples with
    no stroke end, the shipped model file, SI in and N out.
    """
    from npam_ros.estimator import compute_update, EstimatorConfig, EstimatorCore
    cfg = EstimatorConfig()
    npam = compute_update(cfg, cfg.nominal_kinematics).state
    ext = compute_update(EstimatorConfig(model='extended'), cfg.nominal_kinematics).state
    from npam_ros.models import vortex as vortex_model
    print(f'vortex model loop, first use in a process (compile or cache load): '
          f'{vortex_model.warm_up():.2f} s')
    vcore = EstimatorCore(EstimatorConfig(model='vortex', vortex_path='table',
                                          update_worker='inline'))
    vortex = vcore.active.state            # extended + the vortex table (computed inline)
    samples = [(0.3 * math.sin(0.1 * i), 0.4 * math.cos(0.1 * i), 0.2 + 0.5 * math.sin(0.1 * i),
                0.6 * math.cos(0.1 * i)) for i in range(1000)]

    def run_npam():
        f = npam.wrench_sample
        for h, hd, th, thd in samples:
            f(h, hd, th, thd)

    def run_ext():
        f = ext.wrench_sample
        for h, hd, th, thd in samples:
            f(h, hd, th, thd)

    def run_vortex():
        f = vortex.wrench_sample
        for h, hd, th, thd in samples:
            f(h, hd, th, thd)
    a, b = best_pair_us(run_npam, run_ext, 15)
    _, v = best_pair_us(run_npam, run_vortex, 15)
    print(f'estimator model call (1000 samples): NPAM {a / 1000:.2f} us, extended '
          f'{b / 1000:.2f} us (ratio {b / a:.2f}), vortex {v / 1000:.2f} us '
          f'(ratio {v / a:.2f})')
    print(f'vortex table (one per identified motion, background worker): '
          f'{vcore.active.state.table.seconds:.2f} s')
    # 1 s of 1 kHz samples with a rising plunge (no reversal, so no stroke update: the
    # per-sample path alone); pitch oscillates at 3.74 Hz
    w = 2 * math.pi * 3.74
    stream = [(1_000_000_000 + i * 1_000_000, 0.01 + 0.02 * i * 1e-3, 0.02,
               0.17 + 0.52 * math.sin(w * i * 1e-3), 0.52 * w * math.cos(w * i * 1e-3))
              for i in range(1000)]
    cores = {}

    def core_run(model, **values):
        def run():
            core = cores[model] = EstimatorCore(EstimatorConfig(model=model,
                                                                update_worker='inline',
                                                                **values))
            t0 = time.perf_counter()
            for ns, h, hd, th, thd in stream:
                core.add_plunge(ns, h, hd)
                core.add_pitch(ns, th, thd)
            run.elapsed.append(time.perf_counter() - t0)
        run.elapsed = []
        return run
    rn, re_ = core_run('npam'), core_run('extended')
    rv = core_run('vortex', vortex_path='table')
    best_pair_us(rn, re_, 7)
    best_pair_us(rn, rv, 7)
    c_n, c_e = min(rn.elapsed) * 1e6, min(re_.elapsed) * 1e6   # start-up excluded
    c_v = min(rv.elapsed) * 1e6
    n = len(stream)
    print(f'estimator core per paired sample (pair + force + stroke tracking, {n} samples): '
          f'NPAM {c_n / n:.2f} us, extended {c_e / n:.2f} us (ratio {c_e / c_n:.2f}), '
          f'vortex table path {c_v / n:.2f} us (ratio {c_v / c_n:.2f}) (target <= 2; the '
          'marched path: bench_wrench_cost.py)')


if __name__ == '__main__':
    main()
