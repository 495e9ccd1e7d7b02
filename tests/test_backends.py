"""One contract for every step backend of torchfrac.kernels.registry, on every device it names.

A small cracked strip (the seed crack's damage, a broken block whose nodes
are void, random momenta, two members) advances ``N`` steps in float64 and
float32 on each backend, against :func:`torchfrac.stepper.step_fn` in the same
dtype on the same device; the result keeps the State contract (every field's
shape, the model's dtype and device, new memory: nothing of the input is
changed or shared, and a later call leaves an earlier result alone), void
nodes carry no momentum, ``n = 0`` returns the state, and calls chain. A
backend that cannot run here is skipped with the registry's reason (the CPU
ones fail instead where fast paths are required: helpers.kernels_required).
``triton-fused`` needs CUDA: its checks in Triton's CPU interpreter (about
2 s a step here) are tests/test_triton_kernel.py's.
"""

import dataclasses

import pytest
import torch
from helpers import require_or_skip, strip

from torchfrac.kernels import fast, registry
from torchfrac.model import cell_weights, nodal_mass, void_mask
from torchfrac.state import STATE_FIELDS, State
from torchfrac.stepper import init_fn, step_fn

DT = 0.005
N = 20
TOL = {torch.float64: 1e-12, torch.float32: 1e-4}
"""Largest error of a field, relative to its largest value, after N steps (no looser than the cross-tests this
contract replaces: tests/test_void.py's compiled step at 1e-12, test_cpu_kernel.py's at 1e-11 and, float32,
1e-4), the same for the dissipated energy (relative, per member)."""

CASES = [pytest.param(name, dev, id=f"{name}-{dev}", marks=[pytest.mark.heavy] if name == "inductor" else [])
         for name, b in registry.BACKENDS.items() for dev in b.devices]
"""Every backend on every device it names (the compiled ones, 10-30 s of torch.compile each, started first)."""


def _to(x, device: str):
    """``x`` (a tensor, or a dataclass of them: Model, Stencils, State) with its tensors on ``device``."""
    if isinstance(x, torch.Tensor):
        return x.to(device)
    if dataclasses.is_dataclass(x):
        return dataclasses.replace(x, **{f.name: _to(getattr(x, f.name), device) for f in dataclasses.fields(x)
                                         if f.init})
    return x


def _case(dtype: torch.dtype):
    """Two members of a stretched strip with a seed crack, a broken block (void nodes) and random momenta."""
    m, s, _ = strip(H=4.2, W=8.4, G=[2.6, 3.2], relax_u=False, dtype=dtype)
    phi = s.phi.clone()
    phi[..., 8:13, 5:15] = 0.0
    gen = torch.Generator().manual_seed(3)
    p = (1e-4 * torch.randn(s.p.shape, generator=gen, dtype=torch.float64)).to(dtype) * m.free
    s = init_fn(m, s.u, p, phi)
    assert void_mask(m, nodal_mass(m, cell_weights(m, s.phi)[1])).any() and (s.phi < 0.5).any()
    return m, s


def _err(a: State, b: State) -> dict[str, float]:
    return {k: float((getattr(a, k) - getattr(b, k)).abs().max() / getattr(b, k).abs().max().clamp_min(1e-300))
            for k in STATE_FIELDS if k != "dissipated"}


def _close(out: State, ref: State, tol: float) -> None:
    err = _err(out, ref)
    assert max(err.values()) < tol, err
    torch.testing.assert_close(out.dissipated, ref.dissipated, rtol=tol, atol=0)


def _storages(s: State) -> set[int]:
    return {getattr(s, k).untyped_storage().data_ptr() for k in STATE_FIELDS}


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32], ids=["float64", "float32"])
@pytest.mark.parametrize("name, device", CASES)
def test_backend_keeps_the_state_contract_and_follows_step_fn(name, device, dtype):
    backend = registry.get(name)
    m, s = _case(dtype)
    if device != "cpu":
        why = backend.available(m, device)
        if why is not None:
            pytest.skip(f"{name} on {device}: {why}")
        m, s = _to(m, device), _to(s, device)
    why = backend.available(m)
    if device == "cpu":
        require_or_skip(why is None, f"step backend {name!r}", why or "")
    elif why is not None:
        pytest.skip(f"{name} on {device}: {why}")

    adv = backend.advance(m, DT)
    assert adv.path == name and adv.compiled is backend.compiled
    before = {k: getattr(s, k).clone() for k in STATE_FIELDS}
    ref = s
    for _ in range(N):
        ref = step_fn(m, ref, DT)
    out = adv(s, N)

    for k in STATE_FIELDS:
        x, x0 = getattr(out, k), getattr(s, k)
        assert x.shape == x0.shape and x.dtype == m.dtype and x.device == m.device, (k, x.shape, x.dtype, x.device)
        assert torch.equal(x0, before[k]), f"the input's {k} changed"
    assert not _storages(out) & _storages(s), "the result shares memory with the input"
    _close(out, ref, TOL[dtype])
    void = void_mask(m, nodal_mass(m, cell_weights(m, out.phi)[1])).expand_as(out.p)
    assert void.any() and torch.equal(out.p[void], torch.zeros_like(out.p[void]))

    kept = {k: getattr(out, k).clone() for k in STATE_FIELDS}
    again = adv(s, N)
    for k in STATE_FIELDS:
        assert torch.equal(getattr(out, k), kept[k]), f"a later call changed an earlier result's {k}"
        assert torch.equal(getattr(again, k), kept[k]), f"a second call from the same state gave another {k}"
    _close(adv(adv(s, 7), N - 7), ref, TOL[dtype])
    same = adv(s, 0)
    assert all(torch.equal(getattr(same, k), getattr(s, k)) for k in STATE_FIELDS)


def test_the_registry_names_every_path_of_make_advance():
    """make_advance's paths are the registry's names; the CPU ones are the ones chosen by the solver keys here;
    only the fused Triton step is experimental; every device a backend names is a torch device type."""
    assert tuple(registry.BACKENDS) == ("eager", "inductor", "fused", "triton", "triton-fused")
    assert [b.name for b in registry.BACKENDS.values() if b.experimental] == ["triton-fused"]
    assert all(torch.device(d).type == d for b in registry.BACKENDS.values() for d in b.devices)
    assert set(fast.STAGED.values()) <= set(registry.BACKENDS)
    m, _, _ = strip(H=4.2, W=8.4, G=[2.6], relax_u=False)
    assert fast.make_advance(m, DT, "false").path == "eager"
    if registry.get("fused").available(m) is None:
        assert fast.make_advance(m, DT, "true").path == fast.fast_backend(m) == "fused"
    assert fast.fast_backend(m, "inductor") == "inductor"
    with pytest.raises(ValueError, match="unknown step backend 'x'; registered: eager, inductor"):
        registry.get("x")
    assert "device cuda" in registry.get("fused").available(m, "cuda")
    assert "device cpu" in registry.get("triton").available(m)
