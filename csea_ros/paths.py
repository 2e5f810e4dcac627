"""Where the package's configuration lives: the source tree, or the installed share directory."""
from __future__ import annotations

from pathlib import Path


def config_dir() -> Path:
    """``config/`` of the source checkout if present, else ``share/csea_ros/config``."""
    source = Path(__file__).resolve().parent.parent / 'config'
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('csea_ros')) / 'config'
    except Exception:  # noqa: BLE001 - ament index absent or package not installed
        import sys
        return Path(sys.prefix) / 'share' / 'csea_ros' / 'config'


def gait_model_path() -> Path:
    return config_dir() / 'gait' / 'fukuchi2018_fourier.yaml'


def gait_csv_path() -> Path:
    return config_dir() / 'gait' / 'fukuchi2018' / 'knee_0p9ms_mean.csv'
