# Writes a LAMMPS data file of a monodisperse 2D bead-spring melt (the paper's micro model,
# density 4 per r_c^2): python3 make_melt2d_bench.py L N  (square box of side L, chain length N) -> melt2d.data.
# Chains are planar random walks of step 0.7 from random heads; z = 0 in a slab -0.5..0.5 (LAMMPS dimension 2).
import random, math, sys
L=float(sys.argv[1]); N=int(sys.argv[2]); rho=4.0
nb=int(rho*L**2); nc=nb//N; nb=nc*N
random.seed(1)
atoms=[];bonds=[]
aid=0
for c in range(nc):
    x,y=random.random()*L,random.random()*L
    for k in range(N):
        if k>0:
            t=random.random()*2*math.pi
            x+=0.7*math.cos(t);y+=0.7*math.sin(t)
        aid+=1
        atoms.append((aid,c+1,1,x%L,y%L,0.0))
        if k>0: bonds.append((len(bonds)+1,1,aid-1,aid))
with open('melt2d.data','w') as f:
    f.write("2D melt\n\n%d atoms\n%d bonds\n1 atom types\n1 bond types\n\n0 %g xlo xhi\n0 %g ylo yhi\n-0.5 0.5 zlo zhi\n\nMasses\n\n1 1.0\n\nAtoms # bond\n\n"%(nb,len(bonds),L,L))
    for a in atoms: f.write("%d %d %d %.6f %.6f %.6f\n"%a)
    f.write("\nBonds\n\n")
    for b in bonds: f.write("%d %d %d %d\n"%b)
print(nb,nc)
