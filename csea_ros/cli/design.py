"""csea-design: the actuator design study of chapter 4 as a tool.

    csea-design [--gait PATH] [--recorded-mass-kg M] [--mass-kg M] [--cycle-time-s T]
                [--catalogue PATH] [--motor KEY] [--locked-k-s K] [--no-maps] --out DIR

``--gait``: a gait CSV (the columns of ``config/gait/fukuchi2018/knee_0p9ms_mean.csv``), a
Fourier model YAML (``config/gait/*.yaml``) or an MCAP run (``joint_states`` with joint ``knee``
and ``ground_contact``; give ``--recorded-mass-kg``; its measured cycle time is the default
t_gc).  Default: the shipped gait data.  Writes ``DIR/report.md``, PNG figures and
``DIR/design.json``.  Also ``ros2 run csea_ros csea-design``.  Exit 0 on success, 2 on bad input.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from ..model.params import ParameterError


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='csea-design', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--gait', type=Path, default=None)
    ap.add_argument('--recorded-mass-kg', type=float, default=None,
                    help='body mass of the recorded subject (MCAP gait)')
    ap.add_argument('--mass-kg', type=float, default=75.0, help='subject mass m_h (75)')
    ap.add_argument('--cycle-time-s', type=float, default=None,
                    help='t_gc (1.3, or the recorded one of an MCAP gait)')
    ap.add_argument('--catalogue', type=Path, default=None)
    ap.add_argument('--motor', default=None, help='catalogue key of the study motor '
                    '(default: the first, EC 45 flat)')
    ap.add_argument('--locked-k-s', type=float, default=296.0,
                    help='stiffness of the locked SEA, N m/rad (296, section 4.3)')
    ap.add_argument('--no-maps', action='store_true', help='skip Figures 4.10/4.11')
    ap.add_argument('--out', type=Path, required=True)
    args = ap.parse_args(argv)

    from ..design.catalogue import load_catalogue
    from ..design.gait_input import GaitInputError, load_design_gait
    from ..design.report import write_report
    from ..design.study import StudyConfig, run_study
    try:
        catalogue = load_catalogue(args.catalogue)
        if args.motor is not None:
            chosen = [m for m in catalogue.motors if m.key == args.motor]
            if not chosen:
                raise ParameterError(f'--motor {args.motor!r} is not in the catalogue '
                                     f'({", ".join(m.key for m in catalogue.motors)})')
            rest = [m for m in catalogue.motors if m.key != args.motor]
            catalogue = dataclasses.replace(catalogue, motors=tuple(chosen + rest))
        gait = load_design_gait(args.gait, args.recorded_mass_kg)
        t_gc = (args.cycle_time_s if args.cycle_time_s is not None
                else gait.cycle_period_s or 1.3)
        cfg = StudyConfig(subject_mass_kg=args.mass_kg, cycle_period_s=t_gc,
                          locked_stiffness_nm_per_rad=args.locked_k_s,
                          maps=not args.no_maps).validate()
    except (GaitInputError, ParameterError, FileNotFoundError) as exc:
        print(f'csea-design: {exc}', file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    res = run_study(gait, cfg, catalogue)
    paths = write_report(res, args.out)
    wall = time.perf_counter() - t0
    t44, t48, t49 = res['table_4_4']['E_gc'], res['table_4_8']['E_gc'], res['table_4_9']['locked']
    print(f"gait {gait.name}: m_h {cfg.subject_mass_kg:g} kg, t_gc {cfg.cycle_period_s:g} s")
    print(f"  Table 4.4 min E_gc {t44['value']:.2f} J at k_s {t44['k_s_nm_per_rad']:g}, "
          f"i_G {t44['i_G']:g}; Table 4.8 {t48['value']:.2f} J at k_s "
          f"{t48['k_s_nm_per_rad']:g}, i_G {t48['i_G']:g}")
    print(f"  locked (Table 4.9): i_G {t49['i_G']:g}, E_gc {t49['objectives']['E_gc']:.2f} J, "
          f"E_gc,rec {t49['objectives']['E_gc_rec']:.2f} J (+ brake {t49['brake_j']:.2f} J)")
    print(f"  study {res['timings_s']['total']:.1f} s, with report {wall:.1f} s")
    print(f"  report: {paths['report']}\n  json: {paths['json']}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
