"""The envelope's REMUS hold jobs under an observer depth-noise schedule.

Prints, per hold job, the true depth's peak-to-peak over the last 60 s, the RMS commanded fin
rate over the same window and the actuator monitor's detections.

Usage: python bench/envelope_hold_rates.py SPEED EXPONENT MODE   (e.g. 2.0 1.8 pid)
"""
import copy
import sys

import numpy as np

from auv_plant_sim.studies import acceptance_report, envelope_remus

CASES = [(2.0, 0.2, 0.0), (0.8, 0.5, 0.0), (1.0, 0.5, 0.0), (0.8, 0.5, 0.08), (1.5, 0.2, 0.0),
         (2.5, 0.2, 0.0)]


def main(argv):
    speed, exponent, mode = float(argv[0]), float(argv[1]), argv[2]
    jobs = acceptance_report.envelope_jobs('vehicle ' + mode, ('remus100',))
    for u, rate_limit, delay in CASES:
        files, ov = jobs[('remus100', u, rate_limit, delay, 'hold')]
        ov = copy.deepcopy(ov)
        ov.setdefault('depth_controller', {}).update({
            'observer.depth_noise_speed': speed, 'observer.depth_noise_exponent': exponent})
        s, mon = envelope_remus.run_case((files, ov))
        t = np.asarray(s['t'])
        last = t >= t[-1] - 60.0
        z = np.asarray(s['depth_true'])[last]
        rate = np.diff(np.asarray(s['delta_s'])) / np.diff(t)
        rms = float(np.sqrt(np.mean(rate[last[1:]] ** 2)))
        print(f'U {u} fin {rate_limit} delay {delay}: hold p2p {z.max() - z.min():.4f} m, '
              f'RMS fin rate {rms:.3f} rad/s, detections '
              f'{[d[:2] for d in mon["detections"]]}')


if __name__ == '__main__':
    main(sys.argv[1:])
