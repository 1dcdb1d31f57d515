"""
What does a section of the derivation report look like?
=======================================================

``sourceseek report`` runs every proof and study and writes one folder:
Markdown, LaTeX, figures and ``results.json``, where every number of the text
comes from. How do I build one section of it from Python, without touching
anything outside a folder of my own?
"""

import json
import tempfile
import textwrap
from pathlib import Path

import sourceseek

# %%
# Build the Prop. 1 section
# -------------------------
# The report is built in a temporary folder and renamed into place at the end;
# here the whole thing lives in a temporary directory that is removed
# afterwards.

with tempfile.TemporaryDirectory() as tmp:
    out = Path(tmp) / "report"
    summary = sourceseek.build_report(out, quick=True, only=["prop1"],
                                      pdf=False)
    print("files:", summary.files)
    print("sections:", [s for s, _ in summary.sections])
    text = (out / "report.md").read_text()
    results = json.loads((out / "results.json").read_text())

# %%
# The Markdown, first paragraphs
# ------------------------------
# ``report.md`` (and ``report.tex``, compiled to ``report.pdf`` when asked and
# a LaTeX engine is installed) holds the proof step by step: a table of the
# steps, then each step's equation with the paper's label.

paragraphs = [p for p in text.split("\n\n") if p.strip()]
for para in paragraphs[:6]:
    print(textwrap.fill(para, width=78) if not para.startswith("|") else para)
    print()
print(f"... then a table of the {len(results['prop1']['steps'])} steps "
      "and one paragraph per step")

# %%
# The results behind the text
# ---------------------------
# Every number printed in the report is tied to a key of ``results.json``.

print(sorted(results))
print(json.dumps(results["prop1"], indent=1))
