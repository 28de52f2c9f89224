"""Builds the pbac extension with this repository's CMake (see pyproject.toml).

PBAC_CMAKE_BUILD_DIR=DIR reuses an existing, configured build folder (cmake --build only; a
no-op when it is up to date); otherwise a Release build without tests or benchmarks is made in
build/pip. setuptools has no CMake support of its own, hence this small build_ext.
"""

import os
import pathlib
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = pathlib.Path(__file__).resolve().parent


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build_dir = pathlib.Path(os.environ.get("PBAC_CMAKE_BUILD_DIR", ROOT / "build" / "pip"))
        if not (build_dir / "CMakeCache.txt").exists():
            subprocess.run(["cmake", "-S", str(ROOT), "-B", str(build_dir), "-DCMAKE_BUILD_TYPE=Release",
                            "-DPBAC_BUILD_TESTS=OFF", "-DPBAC_BUILD_BENCH=OFF",
                            f"-DPython3_EXECUTABLE={sys.executable}"], check=True)
        subprocess.run(["cmake", "--build", str(build_dir), "--target", "_pbac", "pbac", "-j",
                        str(os.cpu_count() or 1)], check=True)
        built = sorted((build_dir / "python" / "pbac").glob("_pbac*.so"))
        if not built:
            raise RuntimeError(f"cmake built no _pbac module in {build_dir / 'python' / 'pbac'}")
        target = pathlib.Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built[0], target)
        # pbac.train runs the pbac executable: a copy goes into the package (pbac/bin/pbac).
        binary = target.parent / "bin" / "pbac"
        binary.parent.mkdir(exist_ok=True)
        shutil.copy2(build_dir / "apps" / "pbac" / "pbac", binary)


setup(
    packages=["pbac"],
    package_dir={"": "python"},
    ext_modules=[Extension("pbac._pbac", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    # setuptools' own scratch beside the CMake build, not in it.
    options={"build": {"build_base": "build/setuptools"}, "egg_info": {"egg_base": "build"}},
)
