"""Regenerate the stored motor loss/efficiency map from a vehicle file's loss model.

    python -m hubev_gym.plant.motor_map [--vehicle default]
"""

from __future__ import annotations

import argparse

from hubev_gym.config import load_vehicle
from hubev_gym.plant.motor import generate_map, map_path, save_map
from hubev_gym.text_tables import HelpFormatter


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(formatter_class=HelpFormatter, description=__doc__.splitlines()[0])
    ap.add_argument("--vehicle", default="default", help="vehicle config name or YAML path")
    args = ap.parse_args(argv)
    motor = load_vehicle(args.vehicle).motor
    m = generate_map(motor)
    path = map_path(motor)
    save_map(m, path)
    print(f"wrote {path}: {m.loss_w.shape[0]} torques x {m.loss_w.shape[1]} speeds, "
          f"peak efficiency {m.efficiency.max():.4f}")


if __name__ == "__main__":
    main()
