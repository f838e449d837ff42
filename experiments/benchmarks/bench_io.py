"""Output shared by the benchmark scripts of this folder."""
import json
import os


def print_and_write_json(result, path=None, indent=1):
    """Print `result` as JSON and, if `path` is given, write it there atomically (temporary file,
    then rename), so that an interrupted benchmark never leaves a half-written result."""
    text = json.dumps(result, indent=indent)
    print(text)
    if path:
        tmp = path + ".tmp"
        with open(tmp, "w") as f:
            f.write(text + "\n")
        os.replace(tmp, path)
