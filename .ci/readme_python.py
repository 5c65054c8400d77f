"""Run the Python examples of the README's "Python" section, in order, in one
namespace, from the repository root (as a reader would paste them)."""

import pathlib
import re
import sys

readme = pathlib.Path(__file__).resolve().parents[1] / "README.md"
text = readme.read_text()
section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
if not blocks:
    sys.exit("no Python examples found in the README's Python section")
namespace: dict = {}
for k, code in enumerate(blocks, 1):
    print(f"README Python example {k} of {len(blocks)}", flush=True)
    exec(compile(code, f"README.md (Python example {k})", "exec"), namespace)
