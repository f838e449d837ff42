"""Output shared by the twin scripts of this folder."""
import csv
import os


def write_csv_atomic(path, rows, fieldnames):
    """Write `rows` (dicts) as a CSV file with the columns `fieldnames`, atomically (temporary
    file, then rename), so that an interrupted script never leaves a half-written table."""
    tmp = path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fieldnames)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)
