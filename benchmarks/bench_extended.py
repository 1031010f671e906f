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

Target (issue 6): extended ≤ 2× NPAM per sample.

    python benchmarks/bench_extended.py [--repeat 20] [--cases 0002 1003 2000]
"""

import argparse
from dataclasses import replace
import statistics
import time

from npam_ros.cases import thesis_case
from npam_ros.force_model import option2
from npam_ros.unsteady import ExtendedConstants, ExtendedModel, Motion, Terms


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


if __name__ == '__main__':
    main()
