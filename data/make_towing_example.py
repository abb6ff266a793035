"""Make data/towing_example.csv: synthetic towing data from the model itself at
water.linear_form_drag = 0.8 (run from the repository root; about two minutes on 2 cores)."""

from icetank.calibrate import TowingRow, close_clients, synthesize_rows, write_towing_csv
from icetank.scenario import load_scenario

# Table 3: experiment -> (psi_r deg, c, h m)
T3 = {"4100": (170.0, 0.817, 0.0287), "4200": (170.0, 0.677, 0.0287),
      "5100": (180.0, 0.842, 0.0243), "5200": (180.0, 0.702, 0.0243)}


def main():
    sc = load_scenario("data/dypic/exp4100.toml")
    spec = [TowingRow(e, v, h, (0.0, 0.0, 0.0), concentration=c, thickness=t)
            for e, (h, c, t) in T3.items() for v in (0.023, 0.047)]
    rows = synthesize_rows(sc, spec, [4100, 4101], {"water.linear_form_drag": 0.8}, n_workers=2)
    write_towing_csv("data/towing_example.csv", rows, comment=(
        "Example towing data for icetank calibrate (format: README, 'Towing data for calibrate').\n"
        "SYNTHETIC: made by icetank itself (icetank.calibrate.synthesize_rows) from\n"
        "data/dypic/exp4100.toml with water.linear_form_drag = 0.8 (Table 1: 0.4), ice seeds\n"
        "4100 and 4101, at the oblique angles, speeds, concentrations and thicknesses of Table 3.\n"
        "Not measurements: calibrating exp4100.toml to it should give linear_form_drag near 0.8.\n"
        "Loads: mean ice load ON the vessel in {b} [N, N, N m] (resistance: negative X_mean)."))
    close_clients()


if __name__ == "__main__":
    main()
