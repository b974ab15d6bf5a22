"""Planning and compiling: checked ops → segments → samples → proven samples → timeline.

``planner.plan(checked)`` turns ops into motion segments (``trajectory`` times them);
``sampler.sample(plan, robot)`` solves every segment at the control period;
``dryrun.dry_run(checked)`` plans, samples and checks every sample against the robot's limits;
``timeline.compile_timeline`` turns the proven samples into the servo timeline the runtime plays,
and ``timeline`` also reads, writes and validates its files.
"""
