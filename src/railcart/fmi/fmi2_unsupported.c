/* The optional FMI 2.0 co-simulation functions neither build provides (the capability flags of the
 * model description say so), and fmi2CancelStep (no step runs asynchronously): fmi2Error with a
 * message. Included at the end of wrapper.c and standalone.c, after their instance type (RC_INST)
 * is complete. */

static fmi2Status rc_unsupported(fmi2Component c, const char *fn, const char *why)
{
    ENTER(fn, FN_STATE);
    rc_log(I, fmi2Error, "%s: not supported (%s)", fn, why);
    rc_to_error(I);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return rc_unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return rc_unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return rc_unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER("fmi2CancelStep", FN_CANCEL_STEP);
    rc_log(I, fmi2Error, "fmi2CancelStep: not supported: fmi2DoStep always completes before it returns");
    rc_to_error(I);
    return fmi2Error;
}
