"""Gain export: JSON round trip and a C header that compiles and holds the float32 values."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from poise.control import (
    ControllerConfigError,
    Stability,
    c_float_literal,
    c_header,
    to_json,
    write_c_header,
)


def test_json_handles_numpy_complex_enum_and_nan(tmp_path) -> None:
    data = {
        "K": np.array([[1.5, -2.0]]),
        "poles": np.array([-1 + 2j, -1 - 2j]),
        "class": Stability.ASYMPTOTIC,
        "missing": float("nan"),
        "n": np.int64(3),
    }
    text = to_json(data, tmp_path / "g.json")
    back = json.loads((tmp_path / "g.json").read_text())
    assert back == json.loads(text)
    assert back["K"] == [[1.5, -2.0]] and back["poles"][0] == {"re": -1.0, "im": 2.0}
    assert back["class"] == "asymptotic" and back["missing"] is None and back["n"] == 3


def test_float_literals() -> None:
    assert c_float_literal(100) == "100.0f"
    assert c_float_literal(-2.5e-5) == "-2.5e-05f"
    assert np.float32(float(c_float_literal(1 / 3)[:-1])) == np.float32(1 / 3)
    with pytest.raises(ControllerConfigError, match="non-finite"):
        c_float_literal(float("inf"))


def test_header_structure() -> None:
    text = c_header({"POISE_K": [[1.0, 2.0, 3.0]]}, guard="POISE_LQR_H", comment="plant: cubli",
                    scalars={"POISE_DT_S": 0.005}, int_defines={"POISE_N_STATES": 3})  # fmt: skip
    assert text.startswith("/*\n * plant: cubli\n")
    assert "#ifndef POISE_LQR_H\n#define POISE_LQR_H" in text and text.rstrip().endswith(
        "#endif /* POISE_LQR_H */"
    )
    assert "static const float POISE_K[1][3] = {" in text and "#define POISE_K_COLS 3" in text
    assert "static const float POISE_DT_S = 0.005f;" in text and "#define POISE_N_STATES 3" in text
    with pytest.raises(ControllerConfigError, match="identifier"):
        c_header({"1K": [1.0]})
    with pytest.raises(ControllerConfigError, match="1-D or 2-D"):
        c_header({"K": np.zeros((2, 2, 2))})


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_header_compiles_and_holds_float32_values(tmp_path) -> None:
    rng = np.random.default_rng(101)
    K = rng.normal(size=(2, 3)) * 10.0 ** rng.integers(-6, 4, size=(2, 3))
    L = rng.normal(size=4)
    write_c_header(tmp_path / "gains.h", {"POISE_K": K, "POISE_L": L}, guard="GAINS_H",
                   comment="test */ header", scalars={"POISE_DT_S": 0.01})  # fmt: skip
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "gains.h"\n#include "gains.h"\n'
        "int main(void) {\n"
        "  for (int i = 0; i < POISE_K_ROWS; i++) for (int j = 0; j < POISE_K_COLS; j++)\n"
        '    printf("%.9g\\n", (double)POISE_K[i][j]);\n'
        '  for (int i = 0; i < POISE_L_LEN; i++) printf("%.9g\\n", (double)POISE_L[i]);\n'
        '  printf("%.9g\\n", (double)POISE_DT_S);\n  return 0;\n}\n'
    )
    exe = tmp_path / "main"
    cmd = ["gcc", "-std=c99", "-Wall", "-Werror", "-o", str(exe), str(tmp_path / "main.c")]
    subprocess.run(cmd, check=True, capture_output=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout.split()
    expected = np.concatenate([K.ravel(), L, [0.01]]).astype(np.float32)
    np.testing.assert_array_equal(np.array(out, dtype=np.float64).astype(np.float32), expected)
    assert re.search(r"test \* / header", (tmp_path / "gains.h").read_text())


def test_write_c_header_rejects_unknown_keywords(tmp_path) -> None:
    with pytest.raises(TypeError, match="'gaurd'.*accepted: comment, guard, int_defines, scalars"):
        write_c_header(tmp_path / "gains.h", {"K": [1.0]}, gaurd="G_H")
    assert not (tmp_path / "gains.h").exists()
