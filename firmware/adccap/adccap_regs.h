/* Register blocks shared by the STM32G474 (RM0440) and STM32F405 (RM0090) layers: the
 * general-purpose timers, GPIO and the bit helpers. Addresses go through ADCCAP_PERIPH so
 * the host tests can point them at a fake register block.
 *
 * Every macro and type here and in adccap_g4.h / adccap_f4.h is named ADCCAP_* / adccap_*:
 * the binding (modadccap.c) sees them beside ST's CMSIS device header, which names the same
 * registers (TIM_CR1_CEN, TIM2_BASE, ...). adccap_cmsis_<series>.c asserts at compile time that
 * the values agree wherever both name the same register, bit or address. */
#ifndef USLOC_ADCCAP_REGS_H
#define USLOC_ADCCAP_REGS_H

#include <stdint.h>

#define ADCCAP_REG volatile uint32_t

#ifndef ADCCAP_PERIPH
#define ADCCAP_PERIPH(type, addr) ((type *)(uintptr_t)(addr))
#endif

/* TIM2..TIM5: same layout on both families. */
typedef struct {
    ADCCAP_REG CR1, CR2, SMCR, DIER, SR, EGR, CCMR1, CCMR2, CCER, CNT, PSC, ARR;
} adccap_tim_t;
#define ADCCAP_TIM_CR1_CEN (1u << 0)
#define ADCCAP_TIM_CR1_ARPE (1u << 7)
#define ADCCAP_TIM_CR2_MMS_UPDATE (0x2u << 4)
#define ADCCAP_TIM_EGR_UG (1u << 0)
#define ADCCAP_TIM2_BASE 0x40000000u

/* Both layers' TIM2 (32-bit on both chips): stopped, its first period `first_ticks` (the
 * delay), then `period_ticks` each (4 us), TRGO on every update. Counting starts when the
 * layer sets CEN. */
static inline void adccap_tim2_load(adccap_tim_t *tim, uint32_t first_ticks, uint32_t period_ticks) {
    tim->CR1 = 0;
    /* MMS = 000 (reset): the UG below is itself a TRGO. Harmless only because the ADC is
     * not armed for triggers yet (arm sets EXTEN/ADSTART after this), so it converts nothing. */
    tim->CR2 = 0;
    tim->SMCR = 0;
    tim->DIER = 0;
    tim->PSC = 0;
    tim->ARR = first_ticks - 1u;   /* ARPE = 0: the first period takes effect at once */
    tim->EGR = ADCCAP_TIM_EGR_UG;
    tim->SR = 0;
    tim->CR1 = ADCCAP_TIM_CR1_ARPE;
    tim->ARR = period_ticks - 1u;  /* preloaded: every period after the first */
    tim->CR2 = ADCCAP_TIM_CR2_MMS_UPDATE;
}

typedef struct {
    ADCCAP_REG MODER, OTYPER, OSPEEDR, PUPDR, IDR, ODR, BSRR;
} adccap_gpio_t;
#define ADCCAP_GPIO_MODER_ANALOG 0x3u
#define ADCCAP_GPIO_STRIDE 0x400u

/* Cortex-M4 PRIMASK, so the mark pin edge and the timer start are back to back. */
#if defined(__arm__)
static inline uint32_t adccap_irq_save(void) {
    uint32_t primask;
    __asm volatile("mrs %0, primask\n cpsid i" : "=r"(primask)::"memory");
    return primask;
}
static inline void adccap_irq_restore(uint32_t primask) {
    __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}
#else
static inline uint32_t adccap_irq_save(void) {
    return 0;
}
static inline void adccap_irq_restore(uint32_t primask) {
    (void)primask;
}
#endif

/* The trigger mark and the timer start in one instant: the mark pin's BSRR write (when there
 * is one) and CEN back to back, interrupts off between them. */
static inline void adccap_tim2_fire(adccap_tim_t *tim, volatile uint32_t *mark_bsrr,
                                    uint32_t mark_bits) {
    uint32_t primask = adccap_irq_save();
    if (mark_bsrr) {
        *mark_bsrr = mark_bits;
    }
    tim->CR1 = ADCCAP_TIM_CR1_ARPE | ADCCAP_TIM_CR1_CEN;
    adccap_irq_restore(primask);
}

/* Called once per iteration of every register polling loop, before the register is read:
 * nothing on the target; the host tests let a simulated peripheral advance there. */
#ifndef ADCCAP_POLL_HOOK
#define ADCCAP_POLL_HOOK() ((void)0)
#endif
#define ADCCAP_POLL_LIMIT 100000u

/* Bounded wait for (reg & mask) == value: a peripheral that never answers gives an error
 * instead of a hung board. */
static inline int adccap_wait(ADCCAP_REG *reg, uint32_t mask, uint32_t value) {
    for (uint32_t i = 0; i < ADCCAP_POLL_LIMIT; i++) {
        ADCCAP_POLL_HOOK();
        if ((*reg & mask) == value) {
            return 0;
        }
    }
    return -1;
}

/* Where the capture is taken from and where its mark goes. */
typedef struct {
    uint8_t adc_channel;
    uint8_t port;               /* 0 = GPIOA */
    uint8_t pin;
} adccap_pin_t;

typedef struct {
    uint32_t tim_hz;            /* TIM2 kernel clock */
    uint32_t adc_hz;            /* ADC clock */
    uint32_t conv_ns;           /* one conversion, sampling included */
    int smp;                    /* sample-time code chosen */
    volatile uint32_t *mark_bsrr;  /* optional: GPIO BSRR written at the mark (NULL: none) */
    uint32_t mark_bits;
    uint8_t channel;
    void (*delay_us)(uint32_t us);  /* from init: the ADC's start-up delays */
    /* Optional (NULL: none), filled by the binding with MicroPython's dma.h
     * dma_external_acquire/release: arm acquires the capture's DMA stream before it touches
     * the DMA, halt releases it, so dma.c's idle timer does not switch the controller's clock
     * off under a running capture. controller 0/1 = DMA1/DMA2, stream 0-based. */
    void (*dma_acquire)(uint32_t controller, uint32_t stream);
    void (*dma_release)(uint32_t controller, uint32_t stream);
} adccap_dev_t;

#endif
