"""Build hook: compiles the scaling step's numeric kernels (drfctl/_kernels.c).

The C file uses Python's C API and numpy's (its headers from the build environment's numpy,
2.x, whose builds run on numpy 1.23 and later by default: drfctl asks for 1.26). It is
built in place, so an editable install finds it beside its Python module, and shipped in a
wheel as an artifact.
Where it cannot be compiled (no C compiler), the build goes on without it: drfctl then uses
the numpy implementations of the same steps (named in the C file), slower, with results
equal to round-off. No fused multiply-add (-ffp-contract=off): the element-wise kernels
give numpy's bits.

An editable install also compiles the package's bytecode in place, as pip does for a wheel's
files: an editable tree is otherwise compiled on every start wherever Python may not write
it (``PYTHONDONTWRITEBYTECODE``, common in containers), about 0.14 s of CPU per command. A
file edited later is recompiled as usual (its timestamp no longer matches).
"""

from __future__ import annotations

import compileall
import contextlib
import os
import sys
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

KERNEL = "drfctl._kernels"
SOURCE = "drfctl/_kernels.c"


class KernelBuildHook(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name != "wheel":
            return
        if version == "editable":  # best effort: a tree it cannot write is compiled as usual
            with contextlib.suppress(Exception):
                compileall.compile_dir(os.path.join(self.root, "drfctl"), quiet=2)
        try:
            built = self._compile()
        except Exception as exc:  # no compiler, no headers: the numpy fallback serves
            print(f"drfctl: {SOURCE} not compiled ({exc}); using numpy", file=sys.stderr)
            return
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        build_data["artifacts"].append("/" + built)

    def _compile(self) -> str:
        """Compile the kernel in place; its path relative to the project root."""
        import numpy
        from setuptools import Distribution, Extension
        from setuptools.command.build_ext import build_ext

        ext = Extension(
            KERNEL,
            [SOURCE],
            include_dirs=[numpy.get_include()],
            extra_compile_args=["-O2", "-ffp-contract=off"],
        )
        with contextlib.chdir(self.root):
            cmd = build_ext(Distribution({"name": "drfctl", "ext_modules": [ext]}))
            cmd.inplace = True
            cmd.ensure_finalized()
            cmd.run()
            path = os.path.relpath(cmd.get_ext_fullpath(KERNEL), self.root)
        return path.replace(os.sep, "/")
