"""A law on its way to a target, one step at a time (docs/codegen.md):

- ``c_source``: the law's C99 (``wire-sim export``);
- ``sil``: that C compiled for this machine and run as the law (software in the loop);
- ``dsp_target``: the TMS320C30's cost of it, and the law in its 32-bit arithmetic (``wire-sim dsp``);
- ``target``: the float C built for a Cortex-M4F part (ELF, map, sizes), with ``firmware``, the
  bare-metal project around it;
- ``emulator`` and ``cycles``: that build run on an emulated core, its instructions counted and
  timed by a Cortex-M4 cycle model; ``pil``: the build run as the law (processor in the loop).
"""

__all__ = ["GENERATOR", "Cost", "GeneratedCode", "StateField", "c_name", "cost", "generate", "overflowing"]


def __getattr__(name: str):
    """c_source's names, imported on first use (PEP 562): a process that only reads the parts
    table (wire-sim's parser) does without the laws and their compiled core."""
    if name in __all__:
        from . import c_source
        return getattr(c_source, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
