import sys, time, os, importlib.util
from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler import plan, solve, heuristic, feasible
from opportune.schemas.solve import SolveOptions
if os.environ.get("MOD"):
    spec = importlib.util.spec_from_file_location("opportune.components.scheduler.feasible_var", os.environ["MOD"])
    mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)
    solve.feasible = mod; heuristic.Mender = mod.Mender
cnt = [0]
M = solve.feasible.Mender
o1 = M._one
def one(self, *a):
    cnt[0] += 1; return o1(self, *a)
M._one = one
if os.environ.get("CPU"): time.perf_counter = time.process_time
limit = float(sys.argv[1])
for name in sys.argv[2:]:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)
    cnt[0] = 0
    t0 = time.process_time(); w0 = time.time()
    reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=limit, search_share=0.3))
    print(name, reply.solution_type, "first", getattr(reply, "first_schedule_s", None), f"cpu {time.process_time()-t0:.2f} wall {time.time()-w0:.2f} mender-work {cnt[0]//1000}k", flush=True)
