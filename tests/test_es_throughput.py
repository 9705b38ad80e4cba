"""benchmarks/es_throughput.py's layout plumbing: each layout's child process gets the parent's XLA flags with its
own device count, and W2's dense reference counts the products of every device."""

import sys

import jax
import pytest
from benchmark_script import BENCHMARKS, load_benchmark

from evil._xla import SAFE_CPU_FLAG


@pytest.fixture(scope="module")
def es_throughput():
    sys.path.insert(0, str(BENCHMARKS))  # it imports ppo_throughput beside it
    try:
        yield load_benchmark("es_throughput")
    finally:
        sys.path.remove(str(BENCHMARKS))


def test_a_layout_keeps_the_parents_flags_and_sets_its_own_device_count(es_throughput):
    parent = {"XLA_FLAGS": f"{SAFE_CPU_FLAG} --xla_force_host_platform_device_count=4", "OTHER": "kept"}
    two = es_throughput.layout_env(parent, 2, 8)
    assert two["OTHER"] == "kept" and two["EVIL_MEMBER_BATCH"] == "8"
    assert two["XLA_FLAGS"] == f"{SAFE_CPU_FLAG} --xla_force_host_platform_device_count=2"  # replaced, not added
    one = es_throughput.layout_env(parent, 1, 0)
    assert one["XLA_FLAGS"] == SAFE_CPU_FLAG and one["EVIL_MEMBER_BATCH"] == "0"
    assert parent["XLA_FLAGS"].endswith("count=4")  # the parent's own environment is untouched


def test_every_layout_names_a_device_count_and_a_group(es_throughput):
    for section, layouts in es_throughput.LAYOUTS.items():
        assert section in es_throughput.SECTIONS and layouts[0] == (1, 0)  # first: as every stage runs
        assert all(d >= 1 and g >= 0 for d, g in layouts)


def test_the_dense_reference_counts_every_devices_products(es_throughput):
    matmul, a, b, flops = es_throughput._matmul_reference()
    n, calls, devices = es_throughput.MATMUL_N, es_throughput.MATMUL_CALLS, jax.device_count()
    assert a.shape == ((n, n) if devices == 1 else (devices, n, n))  # one device: the plain 2-D product
    assert flops == devices * 2.0 * n**3 * calls
    out = matmul(a, b)
    assert len(out) == calls and out[0].shape == a.shape
    assert float(abs(out[0] - a @ b).max()) < 1e-2  # the products it times are the real ones
