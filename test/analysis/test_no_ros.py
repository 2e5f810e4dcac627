"""The analysis reads runs without ROS: none of its modules imports rclpy."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_analysis_modules_do_not_import_rclpy():
    code = ('import sys\n'
            'import csea_ros.analysis.cli, csea_ros.analysis.columns, csea_ros.analysis.report\n'
            'import csea_ros.analysis.identification, csea_ros.analysis.bag\n'
            'import csea_ros.model.simulation, csea_ros.cli.sim\n'
            'bad = [m for m in sys.modules if m == "rclpy" or m.startswith("rclpy.")]\n'
            'print(bad)\n'
            'sys.exit(1 if bad else 0)\n')
    r = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
