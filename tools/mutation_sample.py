"""A seeded sample of mutmut's mutants, and its kill rate with a 95 % interval (issue 7).

A full mutmut run over the core is hours on one core, so the README's figure is measured on
a sample: the same fraction of every mutated module's mutants (proportional stratified, so
the sample weighs every mutant alike; at least one per module), drawn with a fixed seed.

    CI=true mutmut run --max-children 1 'gib_ros.core.errors*'   # makes every mutant + stats
    CI=true mutmut run --max-children 1 $(python tools/mutation_sample.py pick)
    python tools/mutation_sample.py report

Run from the repository root (mutmut's ``mutants/`` folder is read, never written). The
rate counts "no tests" (a mutant no selected test executes) as not killed, as mutmut's
score does; "killed" and "killed + timeout" are given apart.
"""
import argparse
import collections
import glob
import json
import math
import random
import sys

DEFAULT_N = 700
DEFAULT_SEED = 7


def all_mutants(root='mutants'):
    """{mutant name: exit code or None} over every mutated file's .meta."""
    out = {}
    for path in sorted(glob.glob(f'{root}/**/*.py.meta', recursive=True)):
        with open(path) as f:
            out.update(json.load(f)['exit_code_by_key'])
    if not out:
        sys.exit(f'no mutants under {root}/: run mutmut once first (see the docstring)')
    return out


def module_of(name):
    """'gib_ros.core.scene' from 'gib_ros.core.scene.x_f__mutmut_3' (or '.xǁClassǁ...')."""
    head = name.rsplit('__mutmut_', 1)[0]
    return head[:head.rfind('.x')]


def pick(names, n, seed):
    """n mutants (about; rounded per module), each module's share of them drawn at random."""
    by_module = collections.defaultdict(list)
    for name in sorted(names):
        by_module[module_of(name)].append(name)
    rng = random.Random(seed)
    frac = n / len(names)
    chosen = []
    for module in sorted(by_module):
        group = by_module[module]
        chosen += rng.sample(group, max(1, round(frac * len(group))))
    return sorted(chosen)


def wilson(k, n, z=1.96):
    """95 % Wilson score interval of a proportion k / n."""
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    r = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - r, c + r)


def report(results, sample):
    from mutmut.stats import status_by_exit_code
    status = {m: status_by_exit_code[results[m]] for m in sample}
    counts = collections.Counter(status.values())
    n = len(sample)
    print(f'sample: {n} of {len(results)} mutants')
    for s, c in counts.most_common():
        print(f'  {s:>20}: {c}')
    checked = n - counts['not checked']
    killed, timeout = counts['killed'], counts['timeout']
    for label, k in (('killed', killed), ('killed + timeout', killed + timeout)):
        lo, hi = wilson(k, checked)
        print(f'{label}: {k} / {checked} = {100 * k / max(checked, 1):.1f} % '
              f'(95 % CI {100 * lo:.1f} to {100 * hi:.1f} %)')
    print('by module (killed + timeout / checked):')
    by = collections.defaultdict(collections.Counter)
    for m, s in status.items():
        by[module_of(m)][s] += 1
    for module in sorted(by):
        c = by[module]
        done = sum(c.values()) - c['not checked']
        print(f'  {module:<32} {c["killed"] + c["timeout"]:>4} / {done:<4}'
              + ''.join(f' {s}={c[s]}' for s in sorted(c) if s not in ('killed',)))
    for s in ('survived', 'no tests', 'timeout', 'suspicious', 'segfault'):
        names = sorted(m for m, st in status.items() if st == s)
        if names:
            print(f'{s}:')
            print(''.join(f'  {m}\n' for m in names), end='')


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('what', choices=['pick', 'report'])
    ap.add_argument('--n', type=int, default=DEFAULT_N, help='sample size (%(default)s)')
    ap.add_argument('--seed', type=int, default=DEFAULT_SEED, help='(%(default)s)')
    a = ap.parse_args(argv)
    results = all_mutants()
    sample = pick(results, a.n, a.seed)
    if a.what == 'pick':
        print('\n'.join(sample))
    else:
        report(results, sample)


if __name__ == '__main__':
    main()
