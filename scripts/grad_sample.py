#!/usr/bin/env python3
# Dense sample of ||grad W||_1 of a network certificate over a 2D ROI (untrusted; the lower
# bound the lipschitz note compares with). Usage: grad_sample.py CERT [N]  (N x N grid)
import numpy as np, json, sys
from safetensors.numpy import load_file
cert=json.load(open(sys.argv[1])); import os
d=os.path.dirname(sys.argv[1]); t=load_file(os.path.join(d,cert['value']['path']))
layers=cert['value']['layers']
W=[t[l['weight']].astype(np.float64) for l in layers]; B=[t[l['bias']].astype(np.float64) for l in layers]
sc=np.array([float(v) for v in cert['value']['input']['scale']]); off=np.array([float(v) for v in cert['value']['input']['offset']])
w0=float(layers[0]['frequency']); N=int(sys.argv[2]) if len(sys.argv)>2 else 2001
xs=np.linspace(-2.5,2.5,N); best=0; arg=None
for i0 in range(0,N,100):
    X,Y=np.meshgrid(xs[i0:i0+100],xs,indexing='ij'); P=np.stack([X.ravel(),Y.ravel()],1)
    z=P*sc+off; ds=[]
    for k in range(len(W)-1):
        a=w0*(z@W[k].T+B[k]); ds.append(w0*np.cos(a)); z=np.sin(a)
    g=np.tile(W[-1],(len(P),1))  # (N, h)
    for k in range(len(W)-2,-1,-1):
        g=g*ds[k]; g=g@W[k]
    g=g*sc; n=np.abs(g).sum(1); j=n.argmax()
    if n[j]>best: best=n[j]; arg=P[j]
print("max ||grad W||_1 over %dx%d grid: %.6g at %s"%(N,N,best,arg))
