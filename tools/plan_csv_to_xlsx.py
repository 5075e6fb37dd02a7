#!/usr/bin/env python3
"""Write a recell task table (CSV) as an Excel workbook, numbers as numbers.

    pip install openpyxl
    python3 tools/plan_csv_to_xlsx.py crates/recell-plan/data/chevy_bolt_2017_tasks.csv \
        crates/recell-plan/data/chevy_bolt_2017_tasks.xlsx

With --bad-cell ROW,COLUMN,TEXT the cell at spreadsheet row ROW (1 = header)
in column COLUMN is replaced by TEXT: used to make the malformed-input fixture.
"""
import argparse
import csv

from openpyxl import Workbook

NUMERIC = {"item_count", "na", "taa", "human_s", "robot_s"}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("csv")
    ap.add_argument("xlsx")
    ap.add_argument("--bad-cell")
    args = ap.parse_args()
    with open(args.csv, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    wb = Workbook()
    ws = wb.active
    ws.title = "tasks"
    ws.append(header)
    for r in rows[1:]:
        ws.append([float(v) if header[k] in NUMERIC and v != "" else v for k, v in enumerate(r)])
    if args.bad_cell:
        row, column, text = args.bad_cell.split(",", 2)
        ws.cell(row=int(row), column=header.index(column) + 1, value=text)
    wb.save(args.xlsx)


if __name__ == "__main__":
    main()
