"""Benchmarks of the numpy runtime, with the budgets it must keep (issue 7).

    deeplocnet bench --quick                 # one table: latency, memory, ratios
    deeplocnet bench --quick --check memory  # what CI runs
    from deeplocnet.bench.runner import run_all, catalogue

Modules: ``budgets`` (bench/budgets.toml and the check), ``runner`` (suites
-> report), ``suite_*`` (memory, classifier, filters, start-up), ``reference``
(the two baselines: a plain-numpy filter and the paper's per-pair design),
``models`` (network-D stand-in, LUT, ONNX, torch), ``scenario`` (scans),
``timing`` (medians and p90, wall and CPU), ``report`` (the table, Markdown),
``cli_bench``; tools: ``profile`` (line_profiler over a step) and
``candidates`` (measured optimisation candidates for the runtime).
Anything beyond numpy (torch, onnxruntime) is imported lazily; the runtime
never imports this package.
"""
