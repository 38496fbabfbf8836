#!/usr/bin/python3
"""Cross-check of the planner reference: a second, plain numpy implementation (n rows only, no
masks, the GRU equations written out, its own .tpw/.tpgv parsers) against the stored golden logits.
Usage: /usr/bin/python3 tools/golden/check_reference.py   (prints the max difference per case)"""
import sys, struct, numpy as np

def read_tpgv(p):
    b=open(p,'rb').read(); assert b[:4]==b'TPGV'; v,c,_=struct.unpack_from('<III',b,4); pos=16; out={}
    for _ in range(c):
        (l,)=struct.unpack_from('<I',b,pos); pos+=4; name=b[pos:pos+l].decode(); pos+=l
        dt,nd=struct.unpack_from('<II',b,pos); pos+=8; sh=struct.unpack_from(f'<{nd}I',b,pos); pos+=4*nd
        dtype={1:'<f4',4:'<i4',5:'<f8'}[dt]; n=int(np.prod(sh)) if nd else 1
        out[name]=np.frombuffer(b,dtype,n,pos).reshape(sh); pos+=n*np.dtype(dtype).itemsize
    return out
def read_tpw(p):
    b=open(p,'rb').read(); hdr=struct.unpack_from('<4sHHIIIIQQII',b,0); H,T=hdr[5],hdr[6]
    hp={}; pos=64
    for _ in range(H):
        k,v=struct.unpack_from('<24sq',b,pos); hp[k.rstrip(b'\0').decode()]=v; pos+=32
    ts={}
    for _ in range(T):
        r=struct.unpack_from('<64sII4IQQQIIQ',b,pos); pos+=128
        name=r[0].rstrip(b'\0').decode(); dt,nd=r[1],r[2]; sh=r[3:3+nd]; off,nb,qoff=r[7],r[8],r[9]
        if dt==1: a=np.frombuffer(b,'<f4',nb//4,off).reshape(sh).astype(np.float64)
        else:
            q=np.frombuffer(b,'i1',nb,off).reshape(sh).astype(np.float64); C=sh[0]
            sc=np.frombuffer(b,'<f4',C,qoff).astype(np.float64); zp=np.frombuffer(b,'<i4',C,qoff+4*C)
            a=(q-zp.reshape((C,)+(1,)*(nd-1)))*sc.reshape((C,)+(1,)*(nd-1))
        ts[name]=a
    return hp,ts
sig=lambda x:1/(1+np.exp(-x))
def planner(hp,W,g):
    N=hp['N']; n=int(g['num_nodes'][0]); tgt=int(g['target'][0]); L=hp['gru_layers']; Hh=hp['H']
    rows=[]
    for i in range(n):
        x=[]
        if hp['use_visual']: x+=list(g['features'][i])
        if hp['input_probs']: x+=list(g['probabilities'][i])+[0]*(N-n)
        if hp['input_adj']: x+=list(g['adjacency'][i])+[0]*(N-n)
        x+=[1.0 if i==tgt else 0.0]
        D=g['distances'].astype(np.float64); x+=list(D[i]/D.max())+[0]*(N-n)
        s=[0.0]*N; s[i]=1; x+=s; rows.append(x)
    X=np.array(rows); r=np.zeros((n,hp['R'])); h=np.zeros((L,n,Hh))
    for step in range(hp['steps']):
        if not hp['carry_hidden']: h[:]=0
        nv=np.concatenate([X,r],1)
        agg=np.zeros((n,hp['M']))
        for i in range(n):
            for j in range(n):
                z=np.concatenate([nv[i],nv[j]])
                m=(W['msg_w1.weight']@z+W['msg_w1.bias'])*sig(W['msg_w2.weight']@z+W['msg_w2.bias'])
                if hp['aggregation']: agg[i]+=m; continue
                inp=m
                for l in range(L):
                    wi,wh,bi,bh=[W[f'gru.{k}_l{l}'] for k in ('weight_ih','weight_hh','bias_ih','bias_hh')]
                    gi=wi@inp+bi; gh=wh@h[l,i]+bh
                    rr=sig(gi[:Hh]+gh[:Hh]); zz=sig(gi[Hh:2*Hh]+gh[Hh:2*Hh]); nn_=np.tanh(gi[2*Hh:]+rr*gh[2*Hh:])
                    h[l,i]=(1-zz)*nn_+zz*h[l,i]; inp=h[l,i]
        top = agg/(n if hp['aggregation']==2 else 1) if hp['aggregation'] else h[-1]
        r=np.maximum(0,W['mlp.2.weight']@np.maximum(0,W['mlp.0.weight']@top.T+W['mlp.0.bias'][:,None])+W['mlp.2.bias'][:,None]).T
    lg=(W['head.weight']@r.T+W['head.bias'][:,None]).T[:, :n]
    return lg
import os
d=os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'tests', 'data', 'golden') + '/'
for case,wf in [('planner_adjacency','planner_adjacency'),('planner_no_carry','planner_no_carry'),('planner_no_visual','planner_no_visual'),('planner_sum','planner_sum'),('planner_mean','planner_mean'),('planner_embedded_padded','planner_embedded')]:
    hp,W=read_tpw(d+wf+'.tpw'); g=read_tpgv(d+case+'.tpgv')
    lg=planner(hp,W,g); print(case, 'max |numpy - golden logits|', np.abs(lg-g['logits']).max())
