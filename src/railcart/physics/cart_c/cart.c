/* The cart in C, one translation unit: the stepper (stepper.c, which includes the generated
 * equations of motion) and the setup (setup.c: validation, configuration, start state).
 * railcart.physics.compiled compiles this file into railcart_cart_<hash>.so; the standalone
 * RailCart FMU includes it (fmu_src/RailCart/model.c).
 */
#include "stepper.c"
#include "setup.c"
