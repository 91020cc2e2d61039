"""MDF4 logs through a mapping file: renaming, unit scaling, resampling onto one channel's
time base, dropouts kept across gaps; and the message when asammdf is missing."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from gripwatch.io import LogFormatError, read_log
from gripwatch.io.logs import MDF_GAP_FACTOR

MAPPING = """\
time_base = "speed"

[channels]
speed = "VehSpd"
steer = "SteerRoad"
yaw_rate = "YawRate"
ax = "AccX"
ay = "AccY"
omega_fl = "WhlSpdFL"
gear = "Gear"

[scale]
speed = "km/h"
steer = "deg"
yaw_rate = "deg/s"
omega_fl = "rpm"
"""


def _write_mdf(path, *, gap=None):
    """Channels at three rates; values linear in time so linear interpolation is exact."""
    asammdf = pytest.importorskip("asammdf")
    t_fast = 0.3 + 0.01 * np.arange(201)        # 100 Hz, the time base
    t_slow = 0.3 + 0.02 * np.arange(101)        # 50 Hz
    t_odd = 0.29 + 0.0166 * np.arange(121)      # ~60 Hz, ends before the time base does
    speed_kmh = 72.0 + 10.0 * (t_fast - 0.3)
    mdf = asammdf.MDF(version="4.10")
    mdf.append([
        asammdf.Signal(speed_kmh, t_fast, name="VehSpd", unit="km/h"),
        asammdf.Signal(0.5 * np.ones_like(t_fast), t_fast, name="AccX", unit="m/s^2"),
        asammdf.Signal(np.zeros_like(t_fast), t_fast, name="AccY", unit="m/s^2"),
        asammdf.Signal(np.ones_like(t_fast) * 3, t_fast, name="Gear"),
    ])
    steer_t = t_slow if gap is None else np.delete(t_slow, np.arange(*gap))
    mdf.append([asammdf.Signal(2.0 + 4.0 * steer_t, steer_t, name="SteerRoad", unit="deg")])
    mdf.append([
        asammdf.Signal(-5.0 + 20.0 * t_odd, t_odd, name="YawRate", unit="deg/s"),
        asammdf.Signal(600.0 + 10.0 * t_odd, t_odd, name="WhlSpdFL", unit="rpm"),
    ])
    mdf.save(str(path), overwrite=True)
    return t_fast


def test_mdf4_read_through_mapping(tmp_path):
    path = tmp_path / "drive.mf4"
    t = _write_mdf(path)
    (tmp_path / "map.toml").write_text(MAPPING)
    log = read_log(path, mapping=tmp_path / "map.toml")
    np.testing.assert_array_equal(log.t, t)
    np.testing.assert_allclose(log.frame["speed"], (72.0 + 10.0 * (t - 0.3)) / 3.6, rtol=1e-14)
    np.testing.assert_allclose(log.frame["steer"], np.deg2rad(2.0 + 4.0 * t), rtol=1e-12)
    # past the last yaw-rate and wheel-speed sample (t = 2.282) the value is unknown:
    # dropouts, not guesses
    t_odd_end = 0.29 + 120 * 0.0166
    inside = t <= t_odd_end
    np.testing.assert_allclose(log.frame["yaw_rate"][inside],
                               np.deg2rad(-5.0 + 20.0 * t[inside]), atol=1e-12)
    assert np.isnan(log.frame["yaw_rate"][~inside]).all()
    np.testing.assert_allclose(log.frame["omega_fl"][inside],
                               (600.0 + 10.0 * t[inside]) * 2 * np.pi / 60, rtol=1e-12)
    assert np.isnan(log.frame["omega_fl"][~inside]).all()
    assert log.dropouts["omega_fl"] == int((~inside).sum()) > 0
    assert log.frame["gear"].tolist() == [3.0] * len(t)  # a non-spec key is carried through
    assert log.optional_present == ("omega_fl",)


def test_mdf4_gap_is_left_as_dropouts(tmp_path):
    path = tmp_path / "gap.mf4"
    t = _write_mdf(path, gap=(36, 55))  # steer samples 1.02 .. 1.38 s missing
    (tmp_path / "map.toml").write_text(MAPPING)
    log = read_log(path, mapping=tmp_path / "map.toml")
    steer = log.frame["steer"].to_numpy()
    # the gap's neighbours are at 1.00 and 1.40 s: 0.4 s > 2.5 x 0.02 s
    assert 0.4 > MDF_GAP_FACTOR * 0.02
    dist = np.minimum(np.abs(t - 1.0), np.abs(t - 1.4))
    inside = (t > 1.0) & (t < 1.4)
    far = inside & (dist > 0.02 + 1e-9)
    assert far.sum() == 35  # 1.03 .. 1.37
    assert np.isnan(steer[far]).all()
    known = ~inside | (dist < 0.02 - 1e-9)
    np.testing.assert_allclose(steer[known], np.deg2rad(2.0 + 4.0 * t[known]), rtol=1e-12)
    assert log.dropouts["steer"] == int(np.isnan(steer).sum()) >= 35


def test_mdf4_without_mapping_uses_spec_names(tmp_path):
    asammdf = pytest.importorskip("asammdf")
    t = np.linspace(0.0, 1.0, 11)
    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(np.full_like(t, v), t, name=n) for n, v in
                [("speed", 10.0), ("steer", 0.01), ("yaw_rate", 0.0), ("ax", 0.0),
                 ("ay", 0.1), ("VendorThing", 7.0)]])
    mdf.save(str(tmp_path / "plain.mf4"), overwrite=True)
    log = read_log(tmp_path / "plain.mf4")
    assert list(log.frame.columns) == ["t", "steer", "speed", "yaw_rate", "ax", "ay"]
    np.testing.assert_array_equal(log.frame["speed"], 10.0)


def test_mdf4_mapping_errors(tmp_path):
    path = tmp_path / "drive.mf4"
    _write_mdf(path)
    bad = MAPPING.replace('ay = "AccY"', 'ay = "AccelerationY"')
    with pytest.raises(LogFormatError, match="'AccelerationY' \\(mapped to column 'ay'\\)"):
        read_log(path, mapping={"channels": {"ay": "AccelerationY", "speed": "VehSpd"}})
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(LogFormatError, match="AccelerationY"):
        read_log(path, mapping=tmp_path / "bad.toml")
    unscaled = MAPPING.replace('speed = "km/h"\n', "")
    (tmp_path / "unscaled.toml").write_text(unscaled.replace('steer = "deg"\n', ""))
    # steer left in degrees (2..10 deg) reads as 2..10 rad: refused by the bounds
    with pytest.raises(LogFormatError, match="column 'steer': value .* outside"):
        read_log(path, mapping=tmp_path / "unscaled.toml")
    # a unit of another kind (a speed "in deg/s" read as 1.3 m/s for 20 m/s) is refused
    wrong = MAPPING.replace('speed = "km/h"', 'speed = "deg/s"')
    assert wrong != MAPPING
    (tmp_path / "wrong.toml").write_text(wrong)
    with pytest.raises(LogFormatError, match="speed: 'deg/s' converts to rad/s, but 'speed' "
                                             "is in m/s"):
        read_log(path, mapping=tmp_path / "wrong.toml")


def test_missing_asammdf_says_how_to_install(tmp_path, monkeypatch):
    path = tmp_path / "drive.mf4"
    path.write_bytes(b"MDF     4.10    ")
    monkeypatch.setitem(sys.modules, "asammdf", None)  # import asammdf now raises
    with pytest.raises(ImportError, match=r"pip install gripwatch\[mdf\]"):
        read_log(path)
