# Fig. 5 of the paper from two `stride plan --out` directories, d/no_costs and d/costs:
# horizontal and normal contact forces and base angular velocity, without and with the costs.
# Columns of plan.csv: 1 t, 11..13 angular velocity, 26..37 forces (LF, RF, LH, RH; x, y, z).
set terminal pngcairo size 1400,1000 font ',10' noenhanced
set output d.'/fig5.png'
set datafile separator ','
set grid
set key outside right
set xlabel 't [s]'
set multiplot layout 3,2 title 'single pallet climb: without (left) and with (right) the analytic costs'
do for [run in "no_costs costs"] {
  set ylabel 'horizontal force |f_xy| [N]'
  plot for [l=0:3] d.'/'.run.'/plan.csv' using 1:(sqrt(column(26+3*l)**2 + column(27+3*l)**2)) with lines title columnhead(26+3*l)
}
do for [run in "no_costs costs"] {
  set ylabel 'normal force f_z [N]'
  plot for [l=0:3] d.'/'.run.'/plan.csv' using 1:(column(28+3*l)) with lines title columnhead(28+3*l)
}
do for [run in "no_costs costs"] {
  set ylabel 'base angular velocity [rad/s]'
  plot for [c=11:13] d.'/'.run.'/plan.csv' using 1:(column(c)) with lines lw 2 title columnhead(c)
}
unset multiplot
