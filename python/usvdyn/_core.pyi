"""Type stub of the private extension module ``usvdyn._core`` (checked by ``mypy.stubtest``)."""

from collections.abc import Callable
from typing import Any

__all__ = [
    "VERSION",
    "_bench_rust_batch",
    "_panic_for_test",
    "dissipativity",
    "paper_spec",
    "simulate",
    "simulate_many",
    "validate",
    "vessel_preset",
]

VERSION: str

def simulate(spec: Any, record: bool = True) -> dict[str, Any]: ...
def simulate_many(
    specs: list[Any],
    threads: int = 0,
    record: bool = True,
    progress: Callable[[int, int], object] | None = None,
) -> list[Any]: ...
def validate(spec: Any) -> None: ...
def vessel_preset(name: str) -> dict[str, float]: ...
def paper_spec() -> dict[str, Any]: ...
def _panic_for_test() -> None: ...
def _bench_rust_batch(spec: Any, n: int, threads: int) -> float: ...
def dissipativity(params: Any, half_width: tuple[float, float, float] | list[float], n: int) -> dict[str, Any]: ...
