"""Compiling generated C into a library the tests call through ctypes."""

import ctypes
import shutil
import subprocess


def compile_c(tmp_path, source):
    """``source`` built as a shared library, strictly (C99, pedantic, warnings as errors,
    no fused multiply-adds), and loaded."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler is not None, "a C compiler (cc) is needed for the C export tests"
    src = tmp_path / "model.c"
    src.write_text(source)
    lib = tmp_path / "model.so"
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror",
             "-ffp-contract=off", "-fPIC", "-shared"]
    done = subprocess.run([compiler, *flags, str(src), "-o", str(lib), "-lm"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    return ctypes.CDLL(str(lib))
