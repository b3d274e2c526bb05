"""The Office floor plan (PyLayers ``TA-Office``), shipped so ``deeplocnet demo`` runs offline.

    lay_path, ini_path = office_files()      # written once to a cache folder, then reused

Source: ``TA-Office.lay`` / ``TA-Office.ini`` from the DeepLocNet repository
(github.com/sahibdhanjal/DeepLocNet, MIT licence, copy in
../shared/data/LICENSE-DeepLocNet; PyLayers example layouts), byte for byte as
in ``../shared/data/layouts`` (sha256 checked on every write). The layout
defines its own slabs and materials, so no slab or material database is needed.
Stored zlib + base64 because the package's data-file list lives in pyproject;
a user's own plan is passed with --layout/--ini.
"""

from __future__ import annotations

import base64
import hashlib
import os
import tempfile
import zlib
from pathlib import Path

__all__ = ["office_files", "office_bytes"]

# name -> zlib + base64 content; _SHA256: name -> sha256 of the original file
_FILES: dict[str, str] = {
    "TA-Office.lay": (
    "eNqtWk1vGzcQve+v2JsSVFksyeHHBsjBcB3AgBEHqm+CECj22lYrS4a0TpAU/u8luR+k42E7BJqDkX3mPA5n3nBmJS83u9v9"
    "qrjdHx7WXfmhvF4fuuJbezhu9jv7yCpRdD8eW/vf/VN3s98fimL5uN/suuOqeKeFxd8IU3Ew81JWNTdvLco9qiutmnnJ6qpp"
    "wMHMwbpqpJqXYEHpwNqBTVULCKBq+pVaiHnZWNCxKuNAY590BGoH8gqYjsyV37+SbvsJlMNKCZE5RCsn0B8K6qqel/aHQ3hA"
    "mOwhf5gXiD+JsDuMZrIJyLBImslsdEzqCRo9kP4AMmLyzttImgnxnjNV8QnxbnNWqQnxbnMdDiJZ8GjaLPJ79AmayYEJMhM0"
    "WoKeoOF4oIKfk2Hk+2QJARtNRTjQZMoDNpmygI2mdTj5aCqagI2mwgRsMBU6hGgyVQGbTGXARlMIohgQMegelJ4wHmN9FgSL"
    "5MR6KErCAPFePapqgrvcxNiwTkemg7tcxbtOaJ8JqISJSoj3uRBVzViEimFtA5EIOB/W8rhcuT8PryuoozLi/kjMVMbIgLJm"
    "WFvriIGFsuhDxPq8yEqwKIGszwxUTEUXA5PDWq6jemcwrK1NjPYpssKTsVN9oTSVfLEbG9ZqEBFDPa5tWED7XEl74/EpMX2u"
    "oNLSTJge1hmhQl7UuJCzAPpDiaZiECQhBgyAj/piY5AhlFyxPLZ3D62/ot3v/57t1g/t7H05+3yyuDq/Or/8NJuXs+v9btde"
    "dxZfWpnOS3uDrSz80wJ9Kqwk3j4XnMhgfbc1gTEIIoM9gS1vjAFoDC7Q9j7FGCSRIR0HRWPgjfOhwRg0MQ51ksFkxIEZjKGh"
    "MSiWjKQvAIoTKukEYxkUUqIURFm6MrfNEqUg6tINDLa7ohRUYQpHwVEKojLdRW4nm9cUFugO691x09mJbVa+L68OT63lperV"
    "8UpU8YwoWOUCBHimiYoFl2mNe0GULHdlA2iMOVGy4GOM3kCcKFnGkuHkRMm6m9yOwCiFyDgIoKrnRMlyJ1lAVc+JknVdyg4d"
    "KAVRnQDJnsCJ6nTN+x3OQBQn89WLUxDFKV1XEGgoBFGczN1kAr2SBbXL+ysZp+AZTTpxEJGhb8C9gIzGAGiJCKo4ZbJEhMro"
    "LaBQCp1RIri+hcloT3ihCqI6hVcneoED9eqsk00SctSJSwuo6tTJPgtEdbo3i8QcC5AxCivcC6I6tfcCD6fKGelxCqI6uUp7"
    "YXKGWXyopzZ2d1+gtS6J4lS+EeEURHFqT4GWiOQZbwYJCqo4XTQ5/oIDGbLg6KUlqeJMM6iMiVFJ8jAriYKVOsFrKYiCVenW"
    "IpuMUV2iiVZ1RndSOAVRse4jTZQiEWNFlLFmiVE9xSsyePHAK+rMComBM+WazOAFVFZKZbzgcLQnKJ0xkWMUqdOZjO7P0Sta"
    "Ua9olztO14TOmSoY/mEK9YWswcf/lGfEKmCpUTrFKzJ4BX5iyHhRYEB3TeYkA52MtMp5AUGrQOuMlzFGrwJtMl7cWYaEm4yR"
    "lKEfCBhiFSTmn4RjhtFZBe4XsQZUchgxgj5J0D/SMjnzN3pbG5kx7dH7iKHKP/lqYTSdQQuyY8vb9XV7XJUvvgaYnV5+Ol2c"
    "XZ3N5rNvu/2NhZar+c8P4rmwBputNShunw67Tfd0cN/7uu8TtuuvFv1ycr7wRNf77f7gHP1+v+la5+R2s2u/b266e4sy99zd"
    "b67/cj5bH321bh/W3XC+5cwSzVbPxXTOl6x3h/aHqX+lhV9o2SvWzxcnf1ydeeZXnn7drq3hf3jKUo6enp1fvPaR1/mEi7Pz"
    "Tx8vF6dnv3+Z8mA3+Hhxebl4vQP8fzsUS7uoPWzWW5vJMTwPT26rN+y3+k+nofbxxeNh/3R3v2uPRwt6qc2Om7uHdf9ks9eH"
    "+1+IDIVImOcC8dnTjsuEN3pNM+5Tqcb9M3XD9bBn7JE7/fDnC6ui+AccGPjY"
),
    "TA-Office.ini": (
    "eNqtlLFuwyAQhneego1WIhHgJHYsdUhfIBmyWRlIwDGqDRbGSqKq795jZGFxJo67n/v4Jbjm7o26YGSf+AtztkH2BUGxR1c3"
    "WyV93DWCUUYLRgUD5eCUhmQ79z1qTR9jMjpjw7Q21hCEml6+3BxAGstWDlFyPqyObWtueg1V0MgR6gwKvyQqSE0OJ04oeUxB"
    "wcZorSsmOL9CbiT1R0nxilO+3n5ScgrqeyA1o+TWSUvqhvMLJQ6is581JdIGaHEc4DZwuDNK30H9hxFPeSLD44LiPfDEEp5I"
    "eUWOV9Ll/oqUt8nwxDv8bVLeNsdb7g9tU9wugyuW20O7FFfmcBXFbKG7MsVVucfCKC4W4qoUt8+5ewMOvrx/wpcPehi1l2H2"
    "+icOGsZg9jgz6VbegvPqCkkG4qlzD5DHJU4P6P0PQplK2w=="
),
}
_SHA256 = {
    "TA-Office.lay": "c06cabba80e5040155d2a7e0bcae2db926bd432472e7ed45f0cb1bc8664ed0a1",
    "TA-Office.ini": "2bf78ebfb06ac16fb42df8459a2b2e7fd6fe9b57919bd79d75fa32f7865636f3",
}


def office_bytes(name: str) -> bytes:
    """The original bytes of ``TA-Office.lay`` or ``TA-Office.ini`` (checked against sha256)."""
    if name not in _FILES:
        raise ValueError(f"name == {name!r}, must be one of {sorted(_FILES)}")
    data = zlib.decompress(base64.b64decode(_FILES[name]))
    if hashlib.sha256(data).hexdigest() != _SHA256[name]:
        raise ValueError(f"embedded {name} is corrupt (sha256 mismatch)")
    return data


def office_files(directory: str | os.PathLike[str] | None = None) -> tuple[str, str]:
    """Paths of ``TA-Office.lay`` and ``TA-Office.ini``, written under ``directory`` if needed.

    Default folder: ``$XDG_CACHE_HOME/deeplocnet`` (or ``~/.cache/deeplocnet``),
    then the system temp folder if that is not writable. A file whose content
    differs (an upgraded package) is rewritten atomically.
    """
    if directory is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        candidates = [Path(base) / "deeplocnet", Path(tempfile.gettempdir()) / "deeplocnet"]
    else:
        candidates = [Path(directory)]
    last: OSError | None = None
    for d in candidates:
        try:
            d.mkdir(parents=True, exist_ok=True)
            out = []
            for name in ("TA-Office.lay", "TA-Office.ini"):
                p = d / name
                data = office_bytes(name)
                if not p.is_file() or p.read_bytes() != data:
                    tmp = p.with_name(f"{p.name}.{os.getpid()}.tmp")
                    tmp.write_bytes(data)
                    os.replace(tmp, p)
                out.append(str(p))
            return out[0], out[1]
        except OSError as exc:
            last = exc
    raise OSError(f"cannot write the Office layout under {candidates[-1]}: {last}")
