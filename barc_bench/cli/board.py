"""``barc-bench`` commands of the leaderboard: publish, evaluate, evaluate-agent, submit, leaderboard, verify."""

from __future__ import annotations

import argparse

from barc_bench.cli import ITERATION_HELP, Runner, command


@command("publish", "copy a finished run folder for the leaderboard: config, log, 3 policies, the chain of end states")
def _publish(p: argparse.ArgumentParser):
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (with its checkpoint)")
    p.add_argument("dest", metavar="DEST", help="new folder to create, e.g. leaderboard/runs/mine/Car/barc/seed0")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.benchmark.publish import publish_run

        src, dst = Path(args.run_dir), Path(args.dest)
        if not (src / "config.json").is_file():
            raise ValueError(f"{src}: not a run folder (no config.json)")
        if dst.exists() and (not dst.is_dir() or any(dst.iterdir())):
            raise ValueError(f"{dst} exists and is not an empty folder; publishing never overwrites")
        copied = publish_run(src, dst)
        from barc_bench.experiment.states import kept_iterations

        states = kept_iterations(dst)
        chain = f", states/ ({len(states)} end states)" if states else ", no end states (submit cannot bind it)"
        print(f"publish: {dst}: config.json, log.jsonl, " + ", ".join(f"policies/{p.name}" for p in copied) + chain)
        return 0

    return run


@command("evaluate", "evaluate a run's policy on its task's protocol and append a result record (./results)")
def _evaluate(p: argparse.ArgumentParser):
    p.add_argument("run_dir", metavar="RUN_DIR", help="run folder (config.json, log.jsonl, policies/)")
    p.add_argument(
        "--iteration", type=int, help=f"outer iteration whose policy to evaluate ({ITERATION_HELP}; default: the last)"
    )
    p.add_argument(
        "--results-dir",
        help="folder of <task name>.jsonl files (default: ./results; the leaderboard: barc-bench submit)",
    )

    def run(args: argparse.Namespace) -> int:
        from barc_bench.benchmark.results import results_path
        from barc_bench.benchmark.scoring import evaluate_run, refuse_board, user_results_dir

        results_dir = refuse_board(args.results_dir or user_results_dir())
        rec = evaluate_run(args.run_dir, iteration=args.iteration, results_dir=results_dir)
        path = results_path(results_dir, rec["task"])
        print(
            f"{rec['task']} {rec['method']} seed {rec['seed']} iteration {rec['evaluated_iteration'] + 1} "
            f"(policies/iter_{rec['evaluated_iteration']:04d}.pt): success "
            f"{rec['success_rate']:.3f}, return {rec['mean_return']:.2f} over {rec['n_test_starts']} test starts "
            f"-> {path}"
        )
        return 0

    return run


@command("evaluate-agent", "score an outside agent's barc-bench-mlp-v1 policy file and append its record (./results)")
def _evaluate_agent(p: argparse.ArgumentParser):
    p.add_argument("policy_file", metavar="POLICY", help="a barc-bench-mlp-v1 file (.npz; docs/agents.md)")
    p.add_argument("--task", required=True, help="task id or name, e.g. barc_bench/Car-v0")
    p.add_argument("--seed", type=int, required=True, help="protocol seed (the seed's goal and test starts)")
    p.add_argument("--method", required=True, help="the agent's name on the board (not barc, random or none)")
    p.add_argument("--source", required=True, help="commit or URL of the method's code")
    p.add_argument("--frames", type=int, required=True, help="environment frames trained (declared)")
    p.add_argument("--cpu-hours", type=float, help="CPU-hours of training (declared)")
    p.add_argument("--results-dir", help="folder of <task name>.jsonl files (default: ./results)")

    def run(args: argparse.Namespace) -> int:
        from barc_bench.benchmark.agents import evaluate_agent_file

        a = args
        rec, path = evaluate_agent_file(
            a.policy_file, a.task, a.seed, a.method, a.source, a.frames, a.cpu_hours, a.results_dir
        )
        print(
            f"{rec['task']} {rec['method']} seed {rec['seed']}: success {rec['success_rate']:.3f}, return "
            f"{rec['mean_return']:.2f} over {rec['n_test_starts']} test starts -> {path}"
        )
        return 0

    return run


@command("submit", "append verified records within the protocol's budget to the leaderboard (all or nothing)")
def _submit(p: argparse.ArgumentParser):
    p.add_argument("results", nargs="+", metavar="RESULTS", help="results files or folders, e.g. results/Car.jsonl")
    p.add_argument("--board", default="leaderboard", help="leaderboard folder (results/, runs/, submissions/)")
    p.add_argument("--root", help="folder that relative run_dir / policy_file fields start from (default: here)")
    p.add_argument(
        "--retrain-sample",
        type=int,
        metavar="K",
        help="retrain only K drawn outer iterations besides the first, solving and final ones (default: every "
        "iteration of each run of our curricula; a splice elsewhere escapes K draws with probability 1 - K/m, "
        "m the other iterations, printed)",
    )
    p.add_argument("--sample-seed", type=int, help="the seed of --retrain-sample's draw (default: a fresh one)")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.benchmark.submit import submit

        if args.retrain_sample is not None and args.retrain_sample < 0:
            raise ValueError(f"--retrain-sample takes a number of iterations >= 0, got {args.retrain_sample}")
        root = Path(args.root) if args.root else None
        return (
            1
            if submit(args.results, args.board, root, retrain_sample=args.retrain_sample, sample_seed=args.sample_seed)
            else 0
        )

    return run


@command("leaderboard", "rebuild the leaderboard pages (Markdown, details, HTML) and figures from the result records")
def _leaderboard(p: argparse.ArgumentParser) -> Runner:
    p.add_argument(
        "--results-dir", help="folder of <task name>.jsonl files (default: ./leaderboard/results of the project here)"
    )
    p.add_argument(
        "--out",
        help="ranking page to write (default: leaderboard/README.md, only from the default results; "
        "with --results-dir, --out is required); details.md, index.html and figures/board_<task>.png go beside it",
    )

    def run(args: argparse.Namespace) -> int:
        from barc_bench.benchmark.html import write_html
        from barc_bench.benchmark.page import DETAILS_NAME, HTML_NAME, write_leaderboard
        from barc_bench.benchmark.scoring import default_results_dir
        from barc_bench.benchmark.taskplots import FIGURES_DIR, figure_file, read_figures
        from barc_bench.viz.board import write_figures

        if args.results_dir and not args.out:
            raise ValueError("--results-dir needs --out: the default page is built from the default results only")
        results = args.results_dir or default_results_dir()
        out = write_leaderboard(results, args.out or default_results_dir().parent / "README.md")
        html = write_html(results, out.parent / HTML_NAME)
        figures = read_figures(results)
        write_figures(figures, out.parent, {f.task: figure_file(f.task) for f in figures})
        print(
            f"leaderboard: {out}, {out.parent / DETAILS_NAME}, {html}, "
            f"{len(figures)} figure(s) in {out.parent / FIGURES_DIR}"
        )
        return 0

    return run


@command("claims", "rebuild the paper's claims table (claims.md, the README's table) and its figures from a board")
def _claims(p: argparse.ArgumentParser) -> Runner:
    p.add_argument("--board", default="leaderboard", help="leaderboard folder: results, runs, figures, claims.md")
    p.add_argument(
        "--root",
        help="folder that the records' relative run_dir fields start from, whose README.md gets the compact "
        "table between its claims markers (default: the board's parent folder)",
    )

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.paper.figures import claim_figures
        from barc_bench.paper.report import write_claims
        from barc_bench.paper.spec import load_paper

        board = Path(args.board).resolve()
        if not (board / "results").is_dir():
            raise ValueError(f"{board}: no results folder (a board holds results/<Task>.jsonl)")
        root = Path(args.root).resolve() if args.root else board.parent
        paper = load_paper()
        for path in claim_figures(board, root, paper):
            print(f"figure: {path}")
        readme = root / "README.md"
        print(f"claims: {write_claims(board, root, readme if readme.is_file() else None, paper)}")
        return 0

    return run


@command("verify", "re-derive every result record from its run folder and policy file; non-zero exit on a mismatch")
def _verify(p: argparse.ArgumentParser):
    p.add_argument(
        "results",
        nargs="*",
        metavar="RESULTS",
        help="results files or folders (default: ./leaderboard/results of the project here)",
    )
    p.add_argument(
        "--update",
        action="store_true",
        help="write verified.json beside each results file (the leaderboard marks the rest unverified)",
    )
    p.add_argument("--root", help="folder that relative run_dir fields start from (default: the working directory)")
    p.add_argument(
        "--rederive",
        action="store_true",
        help="append a fresh record after each one that differs only in its evaluated fields (success, return, "
        "solve), as written by an earlier version of the protocol's evaluation; other differences still fail",
    )
    p.add_argument(
        "--retrain",
        type=int,
        nargs="?",
        const=1,
        default=None,
        metavar="N",
        help="also re-train the first N outer iterations (default 1) of each record's run from its config and "
        "compare log rows and policies (bit-identical only on the trainer's CPU type)",
    )
    p.add_argument(
        "--retrain-sample",
        type=int,
        default=0,
        metavar="K",
        help="also re-train K randomly drawn outer iterations of each record's run, each alone from the kept state "
        "before it (states/iter_NNNN.pt), and compare row, policy and end state; runs without kept states are "
        "reported as checked by evaluation only",
    )
    p.add_argument("--sample-seed", type=int, help="the seed of --retrain-sample's draw (default: a fresh one)")
    p.add_argument(
        "--records",
        type=int,
        metavar="N",
        help="verify only N records, drawn with --sample-seed among those bound to their training "
        "(a rotating re-check; CI draws one a day with --retrain-sample 1)",
    )

    p.add_argument(
        "--per-row",
        type=int,
        metavar="K",
        help="re-evaluate only K records of each (task, method) row, drawn with --sample-seed, and check the "
        "others' policy files and logs (a check of a whole board in a time that follows its rows; the test "
        "suite's)",
    )
    p.add_argument(
        "--rows",
        type=int,
        metavar="N",
        help="with --per-row: re-evaluate only N (task, method) rows, drawn with --sample-seed (a fixed time "
        "whatever the board's size; the test suite draws by the date, so every row comes round)",
    )

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from barc_bench.benchmark.results import ResultsError, read_results
        from barc_bench.benchmark.scoring import default_results_dir
        from barc_bench.benchmark.verify import results_files, verify
        from barc_bench.progress import Progress

        root = Path(args.root) if args.root else None
        if args.retrain is not None and args.retrain < 1:
            raise ValueError(f"--retrain takes a number of iterations >= 1, got {args.retrain}")
        if args.retrain_sample < 0:
            raise ValueError(f"--retrain-sample takes a number of iterations >= 1, got {args.retrain_sample}")
        if args.records is not None and (args.records < 1 or args.update):
            raise ValueError("--records takes a number of records >= 1 and does not go with --update")
        if args.per_row is not None and (args.per_row < 1 or args.update):
            raise ValueError("--per-row takes a number of records >= 1 and does not go with --update")
        if args.rows is not None and (args.rows < 1 or args.per_row is None):
            raise ValueError("--rows takes a number of rows >= 1 and goes with --per-row")
        results = args.results or [default_results_dir()]
        total = 0
        for path in results_files(results):
            try:
                total += len(read_results(path))
            except ResultsError:
                pass  # verify reports it
        with Progress(total, "verify", unit="record") as bar:

            def out(line: str) -> None:  # one line per record: above the bar on a terminal
                bar.say(line)
                if line.startswith(("ok ", "FAIL ", "new ", "skip ", "file ")) and " record " in line:
                    bar.step()

            failed = verify(
                results,
                root,
                args.update,
                out=out,
                rederive_records=args.rederive,
                retrain=args.retrain or 0,
                retrain_sample=args.retrain_sample,
                sample_seed=args.sample_seed,
                records_sample=args.records,
                per_row=args.per_row,
                rows_sample=args.rows,
            )
        print(f"verify: {'all records verified' if not failed else f'{failed} record(s) failed'}")
        return 1 if failed else 0

    return run
