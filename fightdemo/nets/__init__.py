"""Networks: the mixture-of-experts motion generator, baselines, training, evaluation, export, runtime, bench.

Importing this package imports nothing heavy; `fightdemo.nets.runtime` never imports torch.
"""
