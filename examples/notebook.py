"""The README's notebook example, as a script: python examples/notebook.py"""
from master import load_scenario, run

res = run(load_scenario("depth_change", ["speed_kn=9", "stop_time_s=120"]))
print(res.status, f"max pitch {res.metrics['max_pitch_deg']:.2f} deg")
df = res.to_dataframe()                     # pandas (pip install -e '.[notebook]')
print(df[["plant.depth_ft", "plant.pitch_deg"]].describe().loc[["min", "max"]])
res.plot().savefig("depth_change_9kn.png", dpi=150)
