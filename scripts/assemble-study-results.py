#!/usr/bin/env python3
# Copies a finished multi-seed study into models/study/ as committed (issue 13): seed 1's
# published .par files at models/study/, the aggregate and seed 1's report in results/, every
# seed's .par files, study.json (paths as `--out results/study` writes them) and table3.md in
# results/seeds/seed-S/, and results/study-summary.json (seed 1's stages; tests/gait.rs reads it).
# Third argument: the whole run's wall time [s]; fourth: the commit that ran it (default HEAD).
import json, shutil, os, glob
import sys
# usage: assemble-study-results.py STUDY_DIR [REPO]  (after `cpg-walk study --seeds 1..5 --out STUDY_DIR`
# and `cpg-walk report STUDY_DIR`; seed 1's report regenerated with `cpg-walk report STUDY_DIR/seed-1`)
# Issue 26: environment SNAPSHOT=DIR when the study ran from a copy DIR/models of models/
# (its paths in study.json and the scenarios are those of models/ here); VARIANT=NAME for a
# study variant (`--variant NAME`): its files go to results/NAME/ (aggregate) and
# results/NAME/seeds/seed-S/, nothing at models/study/, no seed report, no study-summary.json.
import re
RUN=sys.argv[1].rstrip('/'); REPO=(sys.argv[2] if len(sys.argv) > 2 else '.').rstrip('/'); M=REPO+'/models/study'; R=1
SNAP=os.environ.get('SNAPSHOT','').rstrip('/'); VARIANT=os.environ.get('VARIANT','')
RES=M+'/results'+(f'/{VARIANT}' if VARIANT else '')
os.makedirs(RES, exist_ok=True)
# 1. the representative seed's published files at models/study/
if not VARIANT:
    for f in glob.glob(f'{RUN}/seed-{R}/*.par'):
        shutil.copy(f, M)
# 2. results: clear, then aggregate + seed R's report (no report.html: 7.6 MB)
# seeds/ is cleared of what this script writes only: the battery's files there
# (seeds/battery-seeds.md, seeds/robustness/, seeds/seed-S/robustness/, scripts/study-battery.sh)
# are another run's and stay.
keep={'README.md','seeds'} | ({'decoupled'} if not VARIANT else set())
for f in os.listdir(RES):
    p=os.path.join(RES,f)
    if f not in keep:
        shutil.rmtree(p) if os.path.isdir(p) else os.remove(p)
for d in glob.glob(f'{RES}/seeds/seed-*'):
    for f in os.listdir(d):
        if f.endswith(('.par','.scone')) or f in ('study.json','table3.md','cpg-validity.zml'):
            os.remove(os.path.join(d,f))
for f in ['table3-seeds.md','table3-seeds.csv','table3-seeds-all-results.csv','table3-seeds-per-seed.csv','fig-seeds-velocity.svg','mechanism-seeds.md']:
    if os.path.isfile(f'{RUN}/{f}'): shutil.copy(f'{RUN}/{f}', RES)
if os.path.isdir(f'{RUN}/whole-run'): shutil.copytree(f'{RUN}/whole-run', f'{RES}/whole-run')
if not VARIANT:
    for f in os.listdir(f'{RUN}/seed-{R}/report'):
        if f not in ('report.html','README.md'):
            shutil.copy(f'{RUN}/seed-{R}/report/{f}', RES)
def relocate(text, src_dir, dst_dir):
    # Absolute paths into the study folder or the models snapshot, relative to dst_dir.
    def one(m):
        p=m.group(0)
        if p.startswith(src_dir+'/'): return os.path.relpath(dst_dir+p[len(src_dir):], dst_dir)
        if SNAP and p.startswith(SNAP+'/models/'): return os.path.relpath(os.path.abspath(REPO)+p[len(SNAP):], os.path.abspath(dst_dir))
        return p
    return re.sub(r'/[^\s"<>]+', one, text)
def rel(o):
    if isinstance(o,str):
        if SNAP: o=o.replace(SNAP+'/models/','models/')
        return o.replace(RUN+'/','results/study/').replace(os.path.abspath(REPO)+'/','')
    if isinstance(o,list): return [rel(x) for x in o]
    if isinstance(o,dict): return {k:rel(v) for k,v in o.items()}
    return o
# results/README.md: its own header, then seed R's report README from its "Strides:" line
rd=open(f'{RES}/README.md').read() if not VARIANT else ''; sr=open(f'{RUN}/seed-{R}/report/README.md').read()
if 'Strides:' in rd and 'Strides:' in sr:
    open(f'{RES}/README.md','w').write(rd[:rd.index('Strides:')]+sr[sr.index('Strides:'):])
# 3. every seed: its published .par files and study.json (paths as `--out results/study` writes them)
for d in sorted(glob.glob(f'{RUN}/seed-*')):
    s=os.path.basename(d); dst=f'{RES}/seeds/{s}'; os.makedirs(dst, exist_ok=True)
    for f in glob.glob(f'{d}/*.par'): shutil.copy(f, dst)
    # Issue 26: each published result's scenario beside it, its paths relative to the
    # folder (bare replay, `cpg-walk report`), and the validity rule the study applied.
    for f in glob.glob(f'{d}/*.scone'):
        b=os.path.basename(f); t=open(f).read()
        head=(f'# The scenario of {b[:-6]}.par beside it (issue 26): the study copy of models/study/'
              f'{os.path.basename(t.split(chr(10))[0].split()[-1]) if t.startswith("# ") else b} as the study ran it, its paths made\n'
              '# relative to this folder by scripts/assemble-study-results.py, so that `cpg-walk replay` and\n'
              '# `cpg-walk report` work on this folder as committed.\n')
        open(f'{dst}/{b}','w').write(head+relocate(t, d, os.path.abspath(dst)))
    if os.path.isfile(f'{d}/cpg-validity.zml'):
        open(f'{dst}/cpg-validity.zml','w').write(relocate(open(f'{d}/cpg-validity.zml').read(), d, os.path.abspath(dst)))
    j=json.load(open(f'{d}/study.json'))
    json.dump(rel(j), open(f'{dst}/study.json','w'), indent=1, ensure_ascii=False)
    shutil.copy(f'{d}/report/table3.md', f'{dst}/table3.md')
# 4. study-summary.json: seed R's stages in the old shape (tests/gait.rs reads it)
if VARIANT: sys.exit(0)
j=json.load(open(f'{RUN}/seed-{R}/study.json'))
stages=[]
for c in ['ubg','tlu']:
    cs=j['controllers'][c]
    m=cs['mimic']
    stages.append(dict(controller=c, stage='mimic', par=f'{c}-mimic.par', wall_time_s=m.get('wall_time_s'),
        generations_best=m.get('best_generation'), rmse=m.get('rmse'), cpg_frequency_hz=m.get('cpg_frequency_hz'),
        cpg_free_frequency_hz=m.get('cpg_free_frequency_hz'), reference_frequency_hz=m.get('reference_frequency_hz'),
        free_parameters=m.get('free_parameters')))
    r=cs['robustness']; f=cs['full']
    stages.append(dict(controller=c, stage='two-step', par=f'{c}-two-step.par', scenario=f'{c}-full.scone',
        full_wall_time_s=f.get('wall_time_s'), full_best_generation=f.get('best_generation'),
        robust_switch_times=r.get('walking'), chosen_generation=r.get('chosen_generation'), choice=r.get('choice'),
        summary=r['replay']['summary'], fitness=r['replay']['fitness'], valid=r['replay'].get('valid'),
        switched_at_s=r['replay'].get('switched_at_s'), periodic_at_switch=r['replay'].get('periodic_at_switch'),
        failed_checks=r['replay'].get('failed_checks',[])))
    for st in ['step1','step2','step3']:
        x=cs[st]
        stages.append(dict(controller=c, stage=st, par=f'{c}-{st}.par', scenario=f'{c}-{st}.scone',
            wall_time_s=x.get('wall_time_s'), attempts=len(x.get('attempts',[])) or 1, nested_ok=x.get('nested_ok'),
            chosen_generation=x.get('chosen_generation'), choice=x.get('choice'),
            summary=x['replay']['summary'], fitness=x['replay']['fitness'], valid=x['replay'].get('valid'),
            switched_at_s=x['replay'].get('switched_at_s'), periodic_at_switch=x['replay'].get('periodic_at_switch'),
            failed_checks=x['replay'].get('failed_checks',[])))
walls={os.path.basename(d): json.load(open(f'{d}/study.json')).get('total_wall_time_s') for d in sorted(glob.glob(f'{RUN}/seed-*'))}
import subprocess
commit=sys.argv[4] if len(sys.argv) > 4 else subprocess.run(['git','-C',REPO,'rev-parse','--short','HEAD'],capture_output=True,text=True).stdout.strip() or None
summary=dict(commit=commit, command=os.environ.get('COMMAND','cpg-walk study --seeds 1..5 --out results/study --threads 2 && cpg-walk report results/study'),
    seeds=[1,2,3,4,5], representative_seed=R,
    total_wall_time_s=float(sys.argv[3]) if len(sys.argv) > 3 else None, note='Wall time of the whole 5-seed run (both controllers, 2 threads) on the shared 2-core machine; per seed the sum of its stages (task wall times) in per_seed_wall_time_s. The files at models/study/ are seed %d (the first of the set, not chosen by result); every seed\'s files are in results/seeds/seed-S/.'%R,
    per_seed_wall_time_s=walls, engine=os.environ.get('ENGINE','ModelHyfydy default integrator error_control_integrator_psem (accuracy 0.01); reference gait models/gh2010-cadence-h0918v3.par'),
    stages=stages)
json.dump(summary, open(f'{RES}/study-summary.json','w'), indent=1, ensure_ascii=False)
print(walls)
