/* The gear between a motor and the shaft it drives: motor.Drive.reduce of one float, for motor.c
 * (the characteristic) and vfd.c (the converter). M_shaft = i eta M_motor while the motor drives
 * (M_motor n >= 0), i M_motor / eta from n_smooth rpm of back-driving on, linear in between. */
#ifndef RAILCART_GEAR_H
#define RAILCART_GEAR_H

static double rc_gear_reduce(double i, double eta, double n_smooth, double M_motor, double n)
{
    /* rpm, >= 0: the motor drives */
    const double x = M_motor > 0.0 ? n : (M_motor < 0.0 ? -n : 0.0);
    if (x >= 0.0)
        return i * eta * M_motor;
    if (x <= -n_smooth)
        return i * M_motor / eta;
    const double share = 1.0 + x / n_smooth;
    return i * M_motor * (share * eta + (1.0 - share) / eta);
}

#endif
